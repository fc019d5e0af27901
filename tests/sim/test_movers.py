"""Pedestrians that wait (semi-static), walk a path once and leave, and vehicles (sim.physics.pedestrians)."""
from __future__ import annotations

import numpy as np
import pytest

from legosm.errors import ConfigError
from sim.physics.pedestrians import Pedestrians, PedestrianSpec


def test_a_waiting_person_stands_then_walks_once_and_leaves():
    p = PedestrianSpec(path=((0.0, 0.0), (10.0, 0.0)), speed_mps=1.0, mode="once", wait_s=20.0)
    peds = Pedestrians([p])
    assert peds.arc_position(0, 0.0) == (0.0, 1) and peds.arc_position(0, 19.9) == (0.0, 1)
    s, d = peds.arc_position(0, 25.0)
    assert s == pytest.approx(5.0) and d == 1
    assert peds.arc_position(0, 31.0)[1] == 0  # past the end: gone


def test_back_and_forth_with_a_wait():
    p = PedestrianSpec(path=((0.0, 0.0), (4.0, 0.0)), speed_mps=2.0, wait_s=1.0)
    peds = Pedestrians([p])
    assert peds.arc_position(0, 0.5)[0] == 0.0
    assert peds.arc_position(0, 2.0) == (pytest.approx(2.0), 1)
    assert peds.arc_position(0, 4.0) == (pytest.approx(2.0), -1)


def test_bad_movers_are_refused():
    with pytest.raises(ConfigError, match="mode"):
        PedestrianSpec(path=((0, 0), (1, 0)), speed_mps=1.0, mode="twice")
    with pytest.raises(ConfigError, match="kind"):
        PedestrianSpec(path=((0, 0), (1, 0)), speed_mps=1.0, kind="horse")
    with pytest.raises(ConfigError, match="wait_s"):
        PedestrianSpec(path=((0, 0), (1, 0)), speed_mps=1.0, wait_s=-1.0)


def test_a_vehicle_is_one_box_the_lidar_sees_as_dynamic(tmp_path):
    """A shuttle car in a short mine-roadway simulation: its returns carry a dynamic object's label, and it drives
    off after its wait."""
    from legosm.io.sequence import SequenceReader
    from sim.bench.scenario import load_scenario
    from sim.bench.simulate import simulate

    sc = load_scenario("scenarios/mine_roadway_shuttle_car.yaml").model_copy(update={"duration_s": 10.0})
    simulate(sc, tmp_path / "seq", progress=False)
    seq = SequenceReader(tmp_path / "seq")
    dyn = [oid for oid, o in seq.objects.items() if o["class"] == "dynamic"]
    assert len(dyn) == 1
    first = np.isin(seq.labels(0), dyn).sum()
    assert first > 100  # 9 m ahead, 1.2 x 1.4 m of it facing the sensor
    xs = []  # the car's nearest return, world x, at 0 s, just before it leaves (7.5 s) and at the end (10 s)
    for i in (0, 75, len(seq) - 1):
        sc_i, lab = seq[i], seq.labels(i)
        sel = np.isin(lab, dyn)
        p = np.column_stack([sc_i["x"][sel], sc_i["y"][sel], sc_i["z"][sel]]).astype(np.float64)
        T = seq.ground_truth.poses[i]
        xs.append(float(np.min(p @ T[:3, :3].T[:, 0] + T[0, 3])))
    assert abs(xs[1] - xs[0]) < 0.1  # standing: its rear face stays put
    assert xs[2] - xs[1] > 4.0  # then it drives off at 2.5 m/s
