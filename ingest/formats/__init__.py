"""One package per log format, each providing ``ADAPTER`` (an ``ingest.adapter.LogAdapter``).

Inside each: ``read`` (the fast path), ``reference`` (the upstream library's plain loop, the
baseline the fast path is tested against), ``canonical`` (canonical channels and system-ID
windows), plus the record walker or decoders the format needs. ``records`` holds what the
byte-level readers share. The writers live in ``indicial.synth.writers``: ingest reads logs.
"""
