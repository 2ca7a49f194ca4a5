"""The HTML reports: values escaped, every placeholder filled, pages well formed, templates shipped."""

from __future__ import annotations

import re
import tomllib
from fnmatch import fnmatch
from html.parser import HTMLParser

import pytest
from indicial.pipeline import report_html

from ..conftest import ROOT

HOSTILE = "<script>x</script>.bin"
HOSTILE_NAME = "<img src=x onerror=alert(1)>.bin"  # a file name can hold no "/"
PNG = b"\x89PNG\r\n\x1a\n not really a picture"
VOID = {"meta", "img", "br", "hr", "link", "input"}


class Page(HTMLParser):
    """Tags checked for balance; each table's rows as lists of cell texts; the text outside tags."""

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.stack: list[str] = []
        self.tables: list[list[list[str]]] = []
        self.text: list[str] = []
        self.scripts = 0
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        self.scripts += tag == "script"
        if tag in VOID:
            return
        self.stack.append(tag)
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self.tables[-1][-1].append("")

    def handle_endtag(self, tag):
        assert self.stack and self.stack[-1] == tag, f"</{tag}> closes <{self.stack[-1] if self.stack else None}>"
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)
        if self.stack and self.stack[-1] in ("td", "th"):
            self.tables[-1][-1][-1] += data


def _stats() -> dict:
    s = {"n": 6, "mean": 1.23456, "std": 0.0123, "mean_reported_std": 0.00456, "ratio": 2.7, "ratio_ci": [1.9, 4.1],
         "mean_reported_std_corrected": 0.0101, "ratio_corrected": 1.2, "ratio_corrected_ci": [0.8, 1.9],
         "homogeneity_p": 0.31, "input_dependence_p": 0.004}
    return {**s, "by_input": {"3211": {"mean": 1.2, "std": 0.01, "n": 3}, HOSTILE: {"mean": 1.3, "std": 0.02, "n": 3}},
            "by_condition": {"20 m/s": {"mean": 1.25, "n": 6}}}


def _summary() -> dict:
    return {
        "n_logs": 3, "n_maneuvers": 6,
        "failed": [{"log": f"/logs/{HOSTILE}", "reason": "not a log: <b>bad</b> & worse"}],
        "parameters": {"Cmq": {"steady": _stats(), "unsteady": _stats()}, "Cmde": {"steady": _stats()}},
        "verdicts": {"reading": ["Problem 1 ... <not found>", "Problem 3 ... present in Cmde"]},
        "aircraft": "paper-table3 <x>", "estimated_constants": ["deps_dalpha"], "tool_version": "0.1.0",
        "settings_sha": "abc123", "alpha_level": 0.05,
        "rejected_maneuvers": [{"log": f"/logs/{HOSTILE_NAME}", "t_start_s": 1.0, "t_end_s": 9.5, "input": "<doublet>",
                                "reason": "coherence < 0.6"}],
    }


def _doc() -> dict:
    step = {"effect": "vane_offset<i>", "description": "vane ahead of the c.g. & <u>offset</u>",
            "params": {"x_vane": {"value": 1.571, "std": 0.061}}, "misfit_before": 2.82, "misfit_after": 1.25,
            "p_value": 2.1e-97, "indistinguishable_from": ["<q_lag>"]}
    return {"base": "steady", "alpha": 0.01, "conclusion": f"missing: {HOSTILE}",
            "where": [{"output": "alpha<", "band_rad_s": [1.88, 3.82], "kind": "phase", "misfit": 8.69,
                       "p_value": 1e-9}],
            "steps": [step], "candidates": [{"effect": "<tail>", "cv_misfit": 1.2, "misfit": 1.1, "p_value": 0.2}],
            "maneuvers": [{}] * 6, "logs": [f"/logs/{HOSTILE_NAME}"]}


@pytest.fixture(params=["ensemble", "diagnose"])
def page(request) -> str:
    if request.param == "ensemble":
        return report_html.ensemble_page(_summary(), params=["Cmq", "Cmde"], truth={"Cmq": -18.4, "Cmde": -2.93},
                                         figs=[("estimates", PNG), ("ratios", PNG)])
    return report_html.diagnose_page(_doc(), figs={"diagnose_overlay.png": PNG, HOSTILE_NAME: PNG})


def test_values_from_logs_and_file_names_are_escaped(page):
    parsed = Page(page)
    assert parsed.scripts == 0 and "<script>" not in page and "<img src=x" not in page
    assert "<b>bad</b>" not in page and "<u>" not in page and "<i>" not in page
    text = "".join(parsed.text)
    assert HOSTILE in text or HOSTILE_NAME in text  # shown to the reader as written


def test_every_placeholder_is_filled(page):
    assert not re.search(r"\$\{?[A-Za-z_]", page)


def test_page_parses_with_balanced_tags_and_tables(page):
    parsed = Page(page)
    assert parsed.stack == [] and parsed.tables
    for table in parsed.tables:
        assert len(table) >= 2 and {len(r) for r in table} == {len(table[0])}  # a header and rows as wide as it
    assert page.count("data:image/png;base64,") == 2


def test_ensemble_page_numbers_and_empty_lists():
    s = _summary()
    page = report_html.ensemble_page(s, params=["Cmq"], truth=None, figs=[])
    rows = Page(page).tables[0]
    assert rows[1] == ["Cmq", "steady", "6", "1.235", "0.0123", "0.00456", "2.70 [1.90, 4.10]", "0.0101",
                       "1.20 [0.80, 1.90]", "0.31", "0.004", ""]
    s["failed"], s["rejected_maneuvers"] = [], []
    page = report_html.ensemble_page(s, params=["Cmq"], truth=None, figs=[])
    assert page.count("<li>none</li>") == 2


def test_a_missing_or_unknown_field_fails_loudly():
    with pytest.raises(KeyError):
        report_html.render("diagnose.html", conclusion="x")
    fields = {k: "" for k in report_html.template("diagnose.html").get_identifiers() if k != "stylesheet"}
    report_html.render("diagnose.html", **fields)
    with pytest.raises(ValueError, match="no placeholder for conclusoin"):
        report_html.render("diagnose.html", conclusoin="x", **fields)


def test_templates_ship_as_package_data():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    globs = conf["indicial.pipeline.templates"]
    shipped = sorted(p.name for p in (ROOT / "pipeline" / "templates").iterdir() if p.suffix in (".html", ".css"))
    assert shipped and all(any(fnmatch(f, g) for g in globs) for f in shipped), shipped
    assert all(report_html.template(f).template for f in shipped)  # read back through importlib.resources
