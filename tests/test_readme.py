"""The README's examples, run as printed (issue 25).

Every shell command shown in README.md (an indented line starting with ``$ ``) runs through
bash, exactly as printed, in one scratch folder holding a copy of ``sample_logs/``, in the order
the README gives them (later examples read the logs earlier ones wrote); the lines printed under
a command are what it must print, in order, with ``...`` standing for what the README leaves
out and line breaks for any whitespace. ``make demo`` runs the Makefile's own recipe there, and
the demo table is checked against the summary.json it writes. Every TOML file the README shows
is read by the tool's own loader, the Python example runs, and ``make test`` is the one example
not run: it is this suite.

About 30-50 s on a 2-core machine: the commands about 25 s together (the demo's ensemble 8 s, the two
diagnoses 2-3 s each, the design 3.5 s), make demo's recipe 8-10 s, the Python example's ensemble 7 s.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import pytest

from .conftest import ROOT, SAMPLES

README = ROOT / "README.md"
BIN = Path(sys.executable).parent

# One xdist worker for the whole file (make test runs --dist loadgroup): the module's fixtures run every
# shell example of the README (some 30 s), and split over two workers each ran them all.
pytestmark = pytest.mark.xdist_group("readme")


@dataclass(frozen=True)
class Example:
    line: int  # 1-based line of the README where the command is
    command: str
    expected: tuple[str, ...]  # the lines printed under it


def shell_examples(text: str) -> list[Example]:
    """Each ``    $ command`` of an indented block, with the block's lines up to the next ``$``."""
    examples: list[Example] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("    $ "):
            start, command = i, lines[i][6:]
            i += 1
            out = []
            while i < len(lines) and lines[i].startswith("    ") and not lines[i].startswith("    $ "):
                out.append(lines[i][4:])
                i += 1
            examples.append(Example(start + 1, command, tuple(out)))
        else:
            i += 1
    return examples


def fenced(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.S | re.M)


def indented_toml(text: str) -> list[str]:
    """The indented blocks that are TOML (a ``[table]`` first), as the settings example is."""
    blocks = re.findall(r"(?:^(?:    .*)?\n)+", text, flags=re.M)
    out = []
    for b in blocks:
        body = "\n".join(line[4:] for line in b.splitlines())
        if re.match(r"\s*\[[a-z_.]+\]\n", body):
            out.append(body)
    return out


def squash(s: str) -> str:
    return " ".join(s.split())


def missing_fragment(expected: tuple[str, ...], printed: str) -> str | None:
    """The first piece of the README's output (split at ``...``) not printed in order, else None."""
    pos, have = 0, squash(printed)
    for frag in re.split(r"\(\.\.\.\)|\.\.\.", " ".join(expected)):
        frag = squash(frag)
        if not frag:
            continue
        at = have.find(frag, pos)
        if at < 0:
            return frag
        pos = at + len(frag)
    return None


def demo_recipe() -> str:
    """The command ``make demo`` runs, from the Makefile, with $(BIN) this environment's bin."""
    make = (ROOT / "Makefile").read_text()
    recipe = re.search(r"^demo:.*\n\t(.*)$", make, flags=re.M)
    assert recipe, "no demo recipe in the Makefile"
    return recipe.group(1).replace("$(BIN)", str(BIN))


def bash(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}", "MPLBACKEND": "Agg"}
    return subprocess.run(["bash", "-e", "-o", "pipefail", "-c", command], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


TEXT = README.read_text(encoding="utf-8")
EXAMPLES = shell_examples(TEXT)


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    where = tmp_path_factory.mktemp("readme")
    shutil.copytree(SAMPLES, where / "sample_logs")
    return where


@pytest.fixture(scope="module")
def ran(scratch) -> dict[int, subprocess.CompletedProcess[str]]:
    """Every shell example, in the README's order, in the one scratch folder."""
    return {ex.line: bash(ex.command, scratch) for ex in EXAMPLES}


def test_the_readme_has_shell_examples():
    commands = [ex.command.split()[:2] for ex in EXAMPLES]
    assert ["indicial", "inspect"] in commands and ["indicial", "design"] in commands, commands


@pytest.mark.parametrize("ex", EXAMPLES, ids=[f"line{ex.line}" for ex in EXAMPLES])
def test_shell_example_runs_as_printed(ex, ran):
    res = ran[ex.line]
    assert res.returncode == 0, f"README line {ex.line}: {ex.command}\nexit {res.returncode}\n{res.stderr[-3000:]}"
    assert "Traceback" not in res.stderr
    gone = missing_fragment(ex.expected, res.stdout)
    assert gone is None, f"README line {ex.line}: {ex.command}\nnot printed: {gone!r}\nprinted:\n{res.stdout}"


def test_make_demo_and_its_table(scratch):
    """`make demo`'s recipe runs, and the README's demo table is what its summary.json holds."""
    res = bash(demo_recipe(), scratch)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "report: out/demo/report.html" in res.stderr + res.stdout
    summary = json.loads((scratch / "out" / "demo" / "summary.json").read_text())
    assert "26 maneuvers in 5 logs" in TEXT and (summary["n_maneuvers"], summary["n_logs"]) == (26, 5)
    table = re.search(r"^\| param \| model \|.*?\n\|---.*?\n((?:\|.*\n)+)", TEXT, flags=re.M)
    assert table, "no demo table in the README"
    param = None
    rows = 0
    for row in table.group(1).splitlines():
        cells = [c.strip() for c in row.strip("|").split("|")]
        if cells[0]:
            param = cells[0].split()[0]
        got = summary["parameters"][param][cells[1]]
        shown = [cells[2], cells[3], cells[4], *re.findall(r"[-\d.]+", cells[5]), *re.findall(r"[-\d.]+", cells[6]),
                 cells[7]]
        actual = [got["mean"], got["std"], got["mean_reported_std"], got["ratio"], *got["ratio_ci"],
                  got["ratio_corrected"], *got["ratio_corrected_ci"], got["input_dependence_p"]]
        for s, a in zip(shown, actual, strict=True):
            digits = len(s.split(".")[1]) if "." in s else 0
            assert math.isclose(float(s), a, abs_tol=0.5 * 10**-digits + 1e-12), (param, cells[1], s, a)
        rows += 1
    assert rows == 8


def test_make_test_is_this_suite():
    """`make test` is the one example not run here (it runs this file); it is lint and pytest (with one BLAS
    thread per process)."""
    make = (ROOT / "Makefile").read_text()
    assert re.search(r"^test: lint\n\t(\w+=1 )*\$\(PY\) -m pytest", make, flags=re.M)


def test_every_toml_file_shown_is_read_by_the_tool(scratch):
    from indicial.model import Aircraft
    from indicial.pipeline.settings import Settings
    from indicial.synth.campaign import load_campaign

    blocks = fenced(TEXT, "toml")
    settings = indented_toml(TEXT)
    assert len(blocks) == 2 and len(settings) == 1, (len(blocks), len(settings))
    for body in [*blocks, *settings]:
        tomllib.loads(body)
    (scratch / "my_settings.toml").write_text(settings[0])
    s = Settings.from_toml(scratch / "my_settings.toml")
    assert s.band.max_hz == 2.0 and s.estimator.models == ("unsteady",)
    campaign = next(b for b in blocks if "[[log]]" in b)
    aircraft = next(b for b in blocks if "[mass]" in b)
    (scratch / "c.toml").write_text(campaign)
    ac, specs = load_campaign(scratch / "c.toml")
    assert ac.name == "paper-table3" and len(specs) == 2
    (scratch / "plane.toml").write_text(aircraft)
    shown = Aircraft.from_toml(scratch / "plane.toml").to_dict()
    preset = Aircraft.preset("paper-table1").to_dict()
    for key in ("notes", "estimated"):
        shown.pop(key), preset.pop(key)
    assert shown == preset  # "The paper-table1 preset:" is the preset


def test_the_campaign_toml_shown_writes_its_log(scratch):
    (scratch / "camp").mkdir()
    toml = next(b for b in fenced(TEXT, "toml") if "[[log]]" in b)
    (scratch / "camp" / "c.toml").write_text(toml)
    res = bash("indicial campaign c.toml --out logs", scratch / "camp")
    assert res.returncode == 0, res.stderr
    assert (scratch / "camp" / "logs" / "cruise_a.bin").stat().st_size > 0


def test_the_python_example_runs(scratch, monkeypatch, capsys):
    """The 'From Python' block, with the settings file the README shows saved as my_settings.toml."""
    (code,) = fenced(TEXT, "python")
    imports = re.findall(r"^(?:from|import) (\S+)", code, flags=re.M)
    assert set(imports) <= {"pathlib", "indicial.pipeline"}, imports  # the front door only (issue 26)
    (scratch / "my_settings.toml").write_text(indented_toml(TEXT)[0])
    monkeypatch.chdir(scratch)
    exec(compile(code, "README.md", "exec"), {"__name__": "readme"})
    printed = capsys.readouterr().out
    assert len(re.findall(r"^\d \w+ \(", printed, flags=re.M)) == 6, printed  # cruise_b: 6 maneuvers
