"""``--with EFFECT``: the base model plus the effect's terms, in identify's JSON and rows, the hash, diagnose."""

import json

import pytest
from indicial.model import Aircraft
from indicial.pipeline.cli import main
from indicial.pipeline.diagnose import run_diagnose
from indicial.pipeline.settings import Settings
from indicial.synth.campaign import LogSpec, simulate_log

from ..conftest import SAMPLES


def test_with_frees_the_effects_terms_and_changes_the_hash():
    aircraft = Aircraft.preset("paper-table3")
    s = Settings().with_effects(("CLq", "input_delay", "CLq"))
    assert s.estimator.free == ("CLa_t", "Cmq", "Cmde", "CLde", "CLq", "tau_de")
    assert s.digest(aircraft) != Settings().digest(aircraft)
    assert Settings().with_effects(()) == Settings()


def test_identify_with_CLq_reports_it_beside_the_prior(capsys):
    log = str(SAMPLES / "cruise_b.tlog")
    assert main(["identify", log, "--with", "CLq", "--with", "input_delay", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    params = doc["maneuvers"][0]["models"]["steady"]["params"]
    assert set(params) >= {"CLq", "tau_de", "CLde"}
    assert params["CLq"]["predicted"] == pytest.approx(Aircraft.preset("paper-table3").predicted_CLq)
    assert main(["identify", log, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["settings_sha"] != doc["settings_sha"]


def test_an_unknown_effect_is_one_line_and_exit_2(capsys):
    assert main(["identify", str(SAMPLES / "cruise_b.tlog"), "--with", "nonsense"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--with nonsense" in err[0] and "CLq" in err[0]


def test_diagnose_with_CLq_starts_from_the_model_that_has_it(tmp_path):
    aircraft = Aircraft.preset("paper-table3")
    spec = LogSpec(file="clq.tlog", maneuvers=("3211", "chirp", "doublet", "multisine"),
                   effects={"CLq": aircraft.predicted_CLq}, sigma_w=0.05, seed=5)
    simulate_log(aircraft, spec, tmp_path)
    plain = run_diagnose([tmp_path / spec.file], aircraft).diagnosis
    withq = run_diagnose([tmp_path / spec.file], aircraft, settings=Settings().with_effects(("CLq",))).diagnosis
    assert plain.named[:1] == ("CLq",)
    assert "CLq" not in withq.named and "CLq" in withq.base_estimate.params
    assert withq.misfit_base < plain.misfit_base
