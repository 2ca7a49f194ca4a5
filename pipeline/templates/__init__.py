"""The HTML reports' page templates and shared stylesheet (package data, read by ``report_html``)."""
