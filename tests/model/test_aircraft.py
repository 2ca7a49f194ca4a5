"""The aircraft file: validation that names file and key, estimates that say so."""

from __future__ import annotations

from pathlib import Path

import pytest
from indicial.model import Aircraft, AircraftConfigError
from indicial.model.planform import downwash_gradient, helmbold_lift_slope

PRESET = Path(__file__).resolve().parents[2] / "model" / "presets" / "paper-table1.toml"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "plane.toml"
    p.write_text(text)
    return p


def test_presets_load_with_the_papers_numbers():
    a = Aircraft.preset("paper-table1")
    assert a.mass == pytest.approx(13090 / 9.80665) and a.wing.CLa == 4.529 and a.estimated == ()
    assert Aircraft.load("paper-table3").tail.CLa == 2.98


@pytest.mark.parametrize("edit, key, words", [
    (("aspect_ratio = 6.00\n", ""), "wing.aspect_ratio", "missing"),
    (("Iy = 3762.4", "Iy = \"big\""), "mass.Iy", "not a finite number"),
    (("[aero]", "[aero]\nCmw = 3"), "aero.Cmw", "allowed: deps_dalpha"),
    (("sign = 1", "sign = 2"), "elevator.sign", "allowed: 1 or -1"),
    (("l = 4.874 ", "l = 1.0 "), "geometry.l", "must exceed the wing root chord"),
])
def test_errors_name_the_file_the_key_and_what_is_allowed(tmp_path, edit, key, words):
    p = _write(tmp_path, PRESET.read_text().replace(*edit))
    with pytest.raises(AircraftConfigError) as err:
        Aircraft.from_toml(p)
    msg = str(err.value)
    assert str(p) in msg and key in msg and words in msg and "\n" not in msg


def test_unknown_preset_and_bad_toml(tmp_path):
    with pytest.raises(AircraftConfigError, match="built-in presets are paper-table1, paper-table3"):
        Aircraft.preset("cessna")
    with pytest.raises(AircraftConfigError, match="not valid TOML"):
        Aircraft.from_toml(_write(tmp_path, "[wing\n"))


def test_left_out_constants_are_estimated_and_marked(tmp_path):
    import re

    text = PRESET.read_text()
    starts = ("CLa = 4.529", "F = 1.0894", "G = 0.5023", "H = 0.0856", "deps_dalpha = 0.49", "y = 0.379", "z = 0.380")
    for start in starts:
        text = re.sub(rf"^{re.escape(start)}.*\n", "", text, count=1, flags=re.M)
    a = Aircraft.from_toml(_write(tmp_path, text))
    assert set(a.estimated) == {"wing.CLa", "wing.F", "wing.G", "wing.H", "aero.deps_dalpha", "tail.y", "tail.z"}
    # Helmbold reproduces the paper's tabulated slope; the Eq. (9) fit at the preset's l its F, G, H.
    assert a.wing.CLa == pytest.approx(4.529, abs=5e-4) == helmbold_lift_slope(6.0)
    assert a.deps_dalpha == pytest.approx(downwash_gradient(a.wing.CLa, 6.0))
    assert (a.F, a.G, a.H) == pytest.approx((1.0894, 0.5023, 0.0856), rel=0.02)
    assert (a.tail.y, a.tail.z) == pytest.approx((0.379, 0.380))  # A = 4 is a tabulated planform
