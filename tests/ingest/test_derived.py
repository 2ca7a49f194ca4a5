"""Alpha derived from velocity and attitude, for PX4 logs without a vane."""

from __future__ import annotations

import numpy as np
import pytest
from indicial.ingest import ElevatorSetup
from indicial.ingest.derived import alpha_from_velocity, interpolate_quaternions, rotate_to_body
from indicial.ingest.formats.mcap import ADAPTER as mcap_file
from indicial.ingest.formats.ulog import ADAPTER as ulog
from indicial.synth.writers.mcap import write as write_mcap
from indicial.synth.writers.ulog import write as write_ulg
from scipy.spatial.transform import Rotation

from testbed.flights import small_flight

NO_VANE = ("vehicle_angular_velocity", "vehicle_attitude", "airspeed_validated", "actuator_servos",
           "vehicle_air_data", "vehicle_odometry")


def test_rotation_matches_scipy_for_random_attitudes():
    rng = np.random.default_rng(4)
    rot = Rotation.random(50, random_state=rng)
    xyzw = rot.as_quat()
    wxyz = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(rotate_to_body(wxyz, v), rot.inv().apply(v), atol=1e-12)


def test_alpha_of_a_known_flight_state_with_wind():
    # Pitch 5 deg, flight path climbing 1 deg through a 10 m/s headwind: alpha = 4 deg in the air mass.
    theta, gamma, V = np.deg2rad(5.0), np.deg2rad(1.0), 40.0
    q = Rotation.from_euler("ZYX", [0.0, theta, 0.0]).as_quat()
    wxyz = np.array([[q[3], *q[:3]]])
    air = V * np.array([np.cos(gamma), 0.0, -np.sin(gamma)])  # NED: up is -z
    wind = np.array([-10.0, 0.0, 0.0])
    assert alpha_from_velocity(wxyz, (air + wind)[None], wind[None])[0] == pytest.approx(np.deg2rad(4.0), abs=1e-12)


def test_quaternion_interpolation_survives_sign_flips():
    q = np.array([[1.0, 0, 0, 0], [-np.cos(0.01), 0, -np.sin(0.01), 0]])  # the same attitude family, sign flipped
    mid = interpolate_quaternions([0.0, 1.0], q, [0.5])
    assert abs(mid[0, 0]) > 0.99


@pytest.mark.parametrize("writer", ["ulog", "mcap"])
def test_log_without_a_vane_gets_a_derived_estimated_alpha(tmp_path, writer):
    flight = small_flight(duration_s=12.0)
    if writer == "ulog":
        path = tmp_path / "novane.ulg"
        write_ulg(flight, path, topics=NO_VANE)
        log = ulog.read(path)
        channels = ulog.canonical(log, ElevatorSetup(throw_rad=np.deg2rad(20.0)))
    else:
        path = tmp_path / "novane.mcap"
        write_mcap(flight, path, topics=NO_VANE)
        log = mcap_file.read(path)
        channels = mcap_file.canonical(log, ElevatorSetup(throw_rad=np.deg2rad(20.0)))
    a = channels["alpha"]
    assert a.estimated and "derived from vehicle_odometry.velocity" in a.source and "gusts" in a.source
    np.testing.assert_allclose(a.values, flight.sample("alpha", a.time_s), atol=2e-4)  # float32 and interpolation
