"""The moving-sensor rig: its motion obeys its limits, and a rig scenario records scans at vehicle speed."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from legosm.errors import ScenarioError
from sim.bench.scenario import load_scenario, scenario_from_dict
from sim.physics.rig import RigMotion

ROOT = Path(__file__).resolve().parents[2]
ROUTE = [[0.0, -11.35], [18.85, -11.35], [18.85, 8.0]]


def test_motion_starts_moving_and_obeys_its_limits():
    rig = RigMotion(ROUTE, 10.0, corner_radius_m=1.0, max_yaw_rate=math.radians(90.0), max_accel_mps2=3.0)
    assert rig.speed[0] == pytest.approx(10.0)  # already at speed, as a recording begun mid-drive
    # A 90 deg corner of radius 1 shortens the polyline by 2 - pi/2.
    assert rig.length_m == pytest.approx(18.85 + 19.35 - (2.0 - math.pi / 2.0), abs=0.02)
    assert rig.speed.max() <= 10.0 + 1e-9
    assert rig.speed.min() == pytest.approx(math.radians(90.0) * 1.0, rel=1e-6)  # v = w r in the arc
    ds = np.linalg.norm(np.diff(rig.xy, axis=0), axis=1)
    accel = np.diff(rig.speed ** 2) / (2.0 * ds)
    assert np.abs(accel).max() <= 3.0 + 1e-6
    # Poses: continuous, heading along the path, at the route's ends.
    t = np.linspace(0.0, rig.duration_s, 400)
    pos = np.array([rig.pose(ti)[0] for ti in t])
    assert np.linalg.norm(pos[0, :2] - ROUTE[0]) < 1e-9 and np.linalg.norm(pos[-1, :2] - ROUTE[-1]) < 1e-6
    assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() <= 10.0 * (t[1] - t[0]) + 1e-6
    yaw_end = Rotation.from_quat(np.roll(rig.pose(rig.duration_s)[1], -1)).as_euler("zyx")[0]
    assert yaw_end == pytest.approx(math.pi / 2.0, abs=0.02)


def test_ground_sets_height_and_grade_pitch():
    rig = RigMotion([[0.0, 0.0], [20.0, 0.0]], 5.0, vibration_deg=0.0,
                    ground=lambda xy: xy[:, 0] * math.tan(math.radians(3.0)))
    pos, q = rig.pose(2.0)
    assert pos[2] == pytest.approx(pos[0] * math.tan(math.radians(3.0)), abs=1e-3)
    pitch = Rotation.from_quat(np.roll(q, -1)).as_euler("zyx")[1]
    assert pitch == pytest.approx(-math.radians(3.0), abs=1e-4)  # REP-103: nose up on a rising floor


def test_reversal_and_degenerate_routes_are_refused():
    with pytest.raises(ScenarioError, match=r"cannot reverse: the route turns 180 deg at waypoint 1"):
        RigMotion([[0.0, 0.0], [5.0, 0.0], [0.0, 0.0]], 5.0)
    with pytest.raises(ScenarioError, match=r"at least 2 distinct points"):
        RigMotion([[1.0, 1.0], [1.0, 1.0]], 5.0)


def test_scenario_speed_limits_by_kind():
    base = {"world": "loop_corridor", "duration_s": 1.0}
    with pytest.raises(ScenarioError, match=r"robot\.speed_mps: the crawler drives at most 1\.5 m/s .*kind: rig"):
        scenario_from_dict({**base, "robot": {"speed_mps": 3.0}})
    sc = scenario_from_dict({**base, "robot": {"kind": "rig", "speed_mps": 30.0, "route": [[0, -11.35], [10, -11.35]]}})
    assert sc.robot.kind == "rig"
    with pytest.raises(ScenarioError, match=r"robot\.speed_mps: must be <= 40"):
        scenario_from_dict({**base, "robot": {"kind": "rig", "speed_mps": 50.0}})


def test_rig_scenario_records_vehicle_speed_scans():
    from sim.bench.simulate import Simulation

    sc = load_scenario(ROOT / "scenarios" / "loop_corridor_short_vehicle.yaml", {"duration_s": 0.5})
    poses = []
    Simulation(sc).run(lambda res, sim: poses.append(res.T_world_lidar))
    p = np.array([T[:3, 3] for T in poses])
    assert len(p) == 5
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    assert step[0] == pytest.approx(1.0, abs=0.01)  # 10 m/s at 10 Hz from the first sweep on
    assert np.all(np.diff(step) < 0.0)  # then braking for the corner
    assert np.ptp(p[:, 2]) < 0.01  # the loop corridor's floor is level
