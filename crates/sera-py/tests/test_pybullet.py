"""sera in PyBullet, a simulator it did not write (examples/pybullet_closed_loop.py): its
sensors agree with sera's own, and a short closed loop reaches its target without contact."""

import sys
from pathlib import Path

import numpy as np
import pytest

import sera

pb = pytest.importorskip("pybullet")
ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "examples"))
import pybullet_closed_loop as loop  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    return sera.Scene.load("builtin:dual_manipulator_h")


@pytest.fixture(scope="module")
def roadmap(scene):
    return sera.Roadmap.load(str(ROOT / "assets" / "demo" / "graph-6d"), scene)


def test_pybullet_sensors_read_what_seras_sensors_read(scene, roadmap, tmp_path):
    """PyBullet's ray casts from the controller's sensor frames against sera's own sensor
    model on the same configurations: the same echo or none, ranges within sera's 3 mm
    noise and the cone's sampling (12 mm), over 20 scenario starts and 20 random states."""
    world = loop.World(scene, 0.005, loop.collision_only_urdf(tmp_path))
    ctrl = sera.Controller(scene, roadmap)
    model = ctrl.sensor_model()
    own = [(world.arms[1]["body"], world.arms[1]["links"][link]) for _, link in ctrl.sensor_names()]
    rng = np.random.default_rng(7)
    states = [(sc.q1_start, sc.q2_start) for sc in (sera.Scenario(scene, s) for s in range(1000, 1020))]
    lo, hi = scene.joint_limits(1)
    states += [(rng.uniform(lo, hi), rng.uniform(lo, hi)) for _ in range(20)]
    compared = 0
    for q1, q2 in states:
        if scene.check(q1, q2)["in_collision"]:
            continue
        world.set_joints(0, q1)
        world.set_joints(1, q2)
        dist, _ = world.sense(ctrl.sensor_frames(q2), np.asarray(model["bundle"]), model["half_angle_rad"],
                              model["max_range_m"], own)
        ours = np.array([np.nan if d > model["max_range_m"] else (0.0 if d < model["min_range_m"] else d)
                         for d in dist])
        _, theirs = sera.Sensors(scene).poll(0.0, q1, q2)
        assert np.array_equal(np.isnan(ours), np.isnan(theirs)), (q1, q2, ours, theirs)
        both = ~np.isnan(ours)
        assert np.abs(ours[both] - theirs[both]).max() <= 0.012, (q1, q2)
        compared += 1
    world.close()
    assert compared >= 25


def test_a_short_closed_loop_in_pybullet(scene, roadmap, tmp_path):
    """Seed 1000 (mode A, scripted): sera reaches its target in PyBullet without contact, as
    it does in its own simulator."""
    r = loop.episode(scene, roadmap, loop.collision_only_urdf(tmp_path), 1000, "a", "scripted")
    assert r["outcome"] == "success" and r["contact"] is None, r
    assert r["targets_reached"] == 1 and 1.0 < r["execution_s"] < 20.0
    assert r["min_clearance_m"] > 0.0
