"""The house rules: import directions, optional libraries in their rooms, a pinned public surface."""

from __future__ import annotations

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


ROOMS = ("ingest", "model", "pipeline", "synth")


def _absolute_imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            if node.module == "indicial":  # `from indicial import model`
                found |= {f"indicial.{a.name}" for a in node.names}
    return found


def _imports(package: str) -> set[str]:
    """Top-level names a room imports, with `indicial.<room>` shortened to `<room>`."""
    found = set()
    for path in (ROOT / package).rglob("*.py"):
        for name in _absolute_imports(path):
            parts = name.split(".")
            found.add(parts[1] if parts[0] == "indicial" and len(parts) > 1 else parts[0])
    return found


def test_ingest_and_model_never_import_each_other():
    assert not {"model", "pipeline", "synth"} & _imports("ingest")
    assert not {"ingest", "pipeline", "synth"} & _imports("model")


def test_synth_writes_with_ingest_and_model_only():
    """synth (the writers, the truth) sits on ingest and model; only pipeline and tests use it."""
    assert not {"pipeline"} & _imports("synth")
    assert {"ingest", "model"} <= _imports("synth")


def test_ingest_never_writes_logs():
    """Reading is ingest's job, writing synth's: no writer is left in an adapter."""
    writers = {f"{path.relative_to(ROOT)}: {node.name}" for path in (ROOT / "ingest").rglob("*.py")
               for node in ast.walk(ast.parse(path.read_text()))
               if isinstance(node, ast.FunctionDef) and node.name in ("write", "write_log")}
    assert not writers


@pytest.mark.parametrize("folder", ["ingest", "model", "pipeline", "synth", "tests", "bench", "testbed"])
def test_no_bare_room_imports(folder):
    """Every import goes through the one namespace: a bare `import model` would load the
    checkout's folder a second time under another name (or someone else's `model`)."""
    bare = {f"{path.relative_to(ROOT)}: {name}" for path in (ROOT / folder).rglob("*.py")
            for name in _absolute_imports(path) if name.split(".")[0] in ROOMS}
    assert not bare


def _top_imports(folder: str) -> dict[str, set[str]]:
    """file -> the top-level names it imports (absolute imports)."""
    return {str(path.relative_to(ROOT)): {name.split(".")[0] for name in _absolute_imports(path)}
            for path in (ROOT / folder).rglob("*.py")}


def test_bench_stands_on_the_library_and_the_testbed():
    """bench imports no tests (issue 26): what bench and the tests share (the JSBSim flights, hostile logs,
    kill points, the command fuzz, the design loop) lives in testbed/, which imports neither of them."""
    offenders = {f: names & {"tests"} for f, names in _top_imports("bench").items() if "tests" in names}
    offenders |= {f: names & {"tests", "bench"} for f, names in _top_imports("testbed").items()
                  if names & {"tests", "bench"}}
    assert not offenders, offenders


def test_no_test_module_imports_another():
    """A helper two test modules share is in testbed/ (or a conftest fixture), never in a test module
    another one imports: tests/ holds test modules and conftests only, and imports none of them."""
    found = {}
    for path in (ROOT / "tests").rglob("*.py"):
        tree = ast.parse(path.read_text())
        names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {("." * n.level) + (n.module or "") for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        bad = {n for n in names if (n == "tests" or n.startswith(("tests.", "."))) and not n.endswith("conftest")
               and n not in ("tests.conftest",)}
        if bad:
            found[str(path.relative_to(ROOT))] = bad
    helpers = [str(p.relative_to(ROOT)) for p in (ROOT / "tests").rglob("*.py")
               if not p.name.startswith("test_") and p.name not in ("conftest.py", "__init__.py")]
    assert not found and not helpers, (found, helpers)


def test_the_library_imports_no_test_code():
    """The installed rooms never import the checkout's tests, benchmarks or test bed (jsbsim and hypothesis
    are the test extra's, and testbed/ is not installed)."""
    offenders = {f: names & {"tests", "bench", "testbed"} for room in ROOMS for f, names in _top_imports(room).items()
                 if names & {"tests", "bench", "testbed"}}
    assert not offenders, offenders


def test_installed_under_one_namespace(tmp_path):
    """Outside the checkout only `indicial` is importable; the version comes from the metadata."""
    code = ("import importlib.util as u, importlib.metadata as m, indicial; "
            "print([n for n in ('ingest', 'model', 'pipeline', 'synth') if u.find_spec(n)], "
            "indicial.__version__ == m.version('indicial'))")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[] True"


def test_model_needs_numpy_and_scipy_only():
    assert _imports("model") - {"numpy", "scipy", "model", "__future__", "collections", "dataclasses", "functools",
                                "importlib", "itertools", "math", "pathlib", "tomllib", "types", "typing"} == set()


@pytest.mark.parametrize("package", ["model", "ingest", "synth"])
def test_import_loads_no_log_library(package):
    code = (f"import sys, indicial.{package}; "
            "bad = [m for m in ('pymavlink', 'mcap', 'pyulog', 'pandas', 'matplotlib') "
            "if m in sys.modules]; print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_public_surface_is_pinned():
    from indicial import ingest, model, synth
    assert sorted(ingest.__all__) == sorted([
        "CANONICAL", "REQUIRED", "Channel", "DamagedLog", "ElevatorSetup", "FlightLog", "IngestError", "LogAdapter",
        "LogIssue", "MissingChannel", "ReadOptions", "ServoSetup", "Topic", "UnknownFormat",
        "open_log", "canonical_channels", "sniff", "sysid_windows"])
    assert sorted(synth.__all__) == sorted([
        "LogSpec", "SimulatedFlight", "SysIdRun", "TrueManeuver", "load_campaign", "parse_effects", "run_campaign",
        "simulate_log", "simulate_one", "to_flight", "write_log"])
    assert {"Aircraft", "OutputErrorEstimator", "Estimate", "ResponseBasis", "evaluate", "diagnose",
            "time_response", "fit_fgh", "solve_l"} <= set(model.__all__)
    for name in ingest.__all__:
        assert hasattr(ingest, name)
    for name in model.__all__:
        assert hasattr(model, name)
    for name in synth.__all__:
        assert hasattr(synth, name)


def test_every_package_folder_is_installed():
    """pyproject lists the packages by hand (the folders map into one namespace): a new
    sub-package left off the list would be missing from a wheel."""
    import tomllib

    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {v: k for k, v in conf["package-dir"].items()}
    found = set()
    for folder, name in folders.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            found.add(".".join((name, *rel)))
    assert found == set(conf["packages"])


def _module_graph() -> dict[str, set[str]]:
    """Import graph between the project's own modules (relative imports resolved)."""
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"]
    graph: dict[str, set[str]] = {}
    for name, folder in conf.items():
        if name == "indicial":
            continue
        for path in (ROOT / folder).rglob("*.py"):
            rel = path.relative_to(ROOT / folder).with_suffix("").parts
            mod = ".".join((name, *rel)).removesuffix(".__init__")
            package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
            deps = graph.setdefault(mod, set())
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.ImportFrom):
                    base = node.module or ""
                    if node.level:
                        up = package.split(".")[: len(package.split(".")) - node.level + 1]
                        base = ".".join(up + ([base] if base else []))
                    if base.startswith("indicial."):
                        deps.add(base)
                        deps |= {f"{base}.{a.name}" for a in node.names}
                elif isinstance(node, ast.Import):
                    deps |= {a.name for a in node.names if a.name.startswith("indicial.")}
    return {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}


def test_cli_is_a_shell_the_library_never_imports():
    graph = _module_graph()
    offenders = {m for m, deps in graph.items() if not m.startswith("indicial.pipeline.cli")
                 and any(d.startswith("indicial.pipeline.cli") for d in deps)}
    assert not offenders


def test_no_import_cycles_between_modules():
    """Packages' __init__ re-exports are left out: they point down at their own modules."""
    graph = {m: {d for d in deps if not m.startswith(d + ".")} for m, deps in _module_graph().items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(path[path.index(d):] + [d] if d in path else [m, d])
            elif d not in state:
                visit(d, [*path, d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles


#: The modules of model that hold a diagnosis: numbers and frozen results only (issue 26).
DIAGNOSIS_MODULES = ("diagnose.py", "diagnose_search.py", "equivalences.py", "detectability.py", "sensitivities.py")


def _prose(path: Path, *, fstring_words: int = 4, string_words: int = 6) -> list[str]:
    """Strings in ``path`` that read as sentences: an f-string with more than ``fstring_words`` words of
    text, or a constant with more than ``string_words``, outside docstrings and ``raise`` (an error
    message names the value and what is allowed, and belongs where the check is)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Raise):
            skip |= {id(n) for n in ast.walk(node)}
        body = getattr(node, "body", None)
        first = body[0] if isinstance(body, list) and body else None
        if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
            skip.add(id(first.value))  # a docstring
    found = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.JoinedStr):
            skip |= {id(n) for n in node.values}
            words = sum(len(v.value.split()) for v in node.values if isinstance(v, ast.Constant))
            if words > fstring_words:
                found.append(f"{path.name}:{node.lineno} f-string of {words} words")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and len(node.value.split()) > string_words:
            found.append(f"{path.name}:{node.lineno} {node.value[:40]!r}...")
    return found


def test_model_builds_no_sentences():
    """A diagnosis in model is numbers and result objects; its words (verdict, conclusion, the misfits'
    legend, each equivalence in a sentence, the units of the text) are pipeline.diagnose_text's, the one
    renderer of the text output, diagnose.json's prose keys and the HTML report."""
    from indicial.model.diagnose import Diagnosis

    prose = [p for name in DIAGNOSIS_MODULES for p in _prose(ROOT / "model" / name)]
    assert not prose, prose
    assert not {"verdict", "conclusion", "headline"} & set(dir(Diagnosis))


#: Issue 26's limits, for the whole library (the installed rooms and ``indicial/``), with no exceptions: the last
#: modules and functions over them were split by what they hold (model/response.py into response_basis,
#: response_two and response_four; model/estimate.py's result, covariance and record transients; model/aircraft.py's
#: checks; pipeline/settings.py's tables; ingest/signals/maneuvers.py's activity, vetting and detection options).
MAX_FUNCTION_LINES, MAX_MODULE_LINES = 80, 500


def test_library_functions_and_modules_are_small():
    """No function over 80 lines and no module over 500 in the library: a module that grows past the limit is
    split into modules named for what they hold, a function into named steps."""
    long_functions, long_modules = {}, {}
    for room in (*ROOMS, "indicial"):
        for path in (ROOT / room).rglob("*.py"):
            rel, text = str(path.relative_to(ROOT)), path.read_text(encoding="utf-8")
            if text.count("\n") > MAX_MODULE_LINES:
                long_modules[rel] = text.count("\n")
            for n in ast.walk(ast.parse(text)):
                if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.end_lineno is not None:
                    span = n.end_lineno - n.lineno + 1
                    if span > MAX_FUNCTION_LINES:
                        long_functions[f"{rel}:{n.name}"] = max(span, long_functions.get(f"{rel}:{n.name}", 0))
    assert not long_functions and not long_modules, (long_functions, long_modules)


def test_the_row_schema_is_declared_once():
    """Column names of the results table are built in ``pipeline/schema.py`` only: every writer and reader
    in the library and the benchmarks takes them from there (``schema.value_col`` ...)."""
    import re

    built = re.compile(r"""\}_(value|std|std_corrected|predicted)["']|f["']fit_\{|\bf["'](cifer_cost|whiteness_p|"""
                       r"""noise_misfit|adequacy_p)_\{|["'](flagged|model_inadequate)["'] in """)
    offenders = [str(p.relative_to(ROOT)) for folder in ("pipeline", "bench") for p in (ROOT / folder).rglob("*.py")
                 if p.name != "schema.py" and built.search(p.read_text())]
    assert not offenders


def test_no_library_module_imports_the_batch_runner_for_file_helpers():
    """The results store (``pipeline.store``) holds the writes and the loaders, the ingest registry finds the
    logs (``find_logs``); only the ensemble runs a batch and imports ``pipeline.batch``."""
    graph = _module_graph()
    users = {m for m, deps in graph.items() if "indicial.pipeline.batch" in deps and ".cli" not in m}
    assert users <= {"indicial.pipeline.ensemble"}, users
