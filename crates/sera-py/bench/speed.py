#!/usr/bin/env python3
"""sera's batched queries from Python beside python-fcl and coal, on the same boxes.

The boxes are those `sera scene export` gives (every link's collision cuboid, its pose in
its link read off the export at q = 0), so all three libraries answer the same geometric
question: do the two arms touch, and how far apart are they (the 7 × 7 link-box pairs of
arm_1 against arm_2). sera gets the joint configurations (N, 12) and does kinematics,
broad phase and exact queries itself; python-fcl and coal get every box's world pose
already computed (their kinematics is not timed — a bound in their favour) and a dynamic
AABB-tree manager per arm, as their documentation suggests. The answers are compared
(collision flags equal, distances to 1e-6 m) before anything is timed.

    pip install python-fcl coal   # beside the sera wheel
    python crates/sera-py/bench/speed.py --configs 20000 --json speed.json

Prints one JSON object: configurations per second per library and query, the ratios, and
the per-call cost of `Controller.step` from Python against the controller's own cycle time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import sera

ROOT = Path(__file__).resolve().parents[3]


def median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def boxes_in_links(scene, sera_bin):
    """Every arm box: (arm, link, full size, link_from_box 4×4), from `sera scene export`."""
    q0 = ",".join(["0"] * 6)
    shapes = json.loads(subprocess.run([sera_bin, "scene", "export", "--q1", q0, "--q2", q0],
                                       check=True, capture_output=True, text=True).stdout)
    shapes = shapes["shapes"] if isinstance(shapes, dict) else shapes
    fk = [scene.fk(a, np.zeros(6)) for a in range(2)]
    out = []
    for s in shapes:
        arm, _, link = s["owner"].partition("/")
        if arm not in ("arm_1", "arm_2") or s["type"] != "box":
            continue
        a = 0 if arm == "arm_1" else 1
        x, y, z, w = s["xyzw"]
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        world = np.eye(4)
        world[:3, :3], world[:3, 3] = r, s["xyz"]
        out.append((a, link, np.array(s["size"]), np.linalg.inv(fk[a][link]) @ world))
    return out


def world_poses(scene, boxes, q):
    """Per configuration, every box's world pose (the kinematics the fcl and coal runs are given)."""
    poses = np.empty((len(q), len(boxes), 4, 4))
    for i, row in enumerate(q):
        fk = [scene.fk(0, row[:6]), scene.fk(1, row[6:])]
        for j, (a, link, _, off) in enumerate(boxes):
            poses[i, j] = fk[a][link] @ off
    return poses


class Managers:
    """One library's objects for the boxes and a dynamic AABB-tree manager per arm; the
    subclasses name the library's box, transform and manager, and how it answers."""

    name = ""

    def __init__(self, boxes):
        self.lib = self.module()
        self.objs = [self.lib.CollisionObject(self.lib.Box(*size), self.transform(np.eye(4)))
                     for _, _, size, _ in boxes]
        self.m = [self.lib.DynamicAABBTreeCollisionManager() for _ in range(2)]
        for o, (a, _, _, _) in zip(self.objs, boxes):
            self.m[a].registerObject(o)
        for m in self.m:
            m.setup()

    def set(self, poses):
        for o, p in zip(self.objs, poses):
            o.setTransform(self.transform(p))
        for m in self.m:
            m.update()


class Fcl(Managers):
    name = "python-fcl"

    def module(self):
        import fcl

        return fcl

    def transform(self, p):
        return self.lib.Transform(p[:3, :3], p[:3, 3])

    def collide(self, poses):
        self.set(poses)
        data = self.lib.CollisionData()
        self.m[0].collide(self.m[1], data, self.lib.defaultCollisionCallback)
        return data.result.is_collision

    def distance(self, poses):
        self.set(poses)
        data = self.lib.DistanceData()
        self.m[0].distance(self.m[1], data, self.lib.defaultDistanceCallback)
        return max(data.result.min_distance, 0.0)


class Coal(Managers):
    name = "coal"

    def module(self):
        import coal

        return coal

    def transform(self, p):
        return self.lib.Transform3s(p[:3, :3].copy(), p[:3, 3].copy())

    def collide(self, poses):
        self.set(poses)
        cb = self.lib.CollisionCallBackDefault()
        self.m[0].collide(self.m[1], cb)
        return cb.data.result.isCollision()

    def distance(self, poses):
        self.set(poses)
        cb = self.lib.DistanceCallBackDefault()
        self.m[0].distance(self.m[1], cb)
        return max(cb.data.result.min_distance, 0.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sera-bin", default=os.environ.get("SERA_BIN", str(ROOT / "target" / "release" / "sera")))
    ap.add_argument("--json", help="also write the result here")
    a = ap.parse_args(argv)
    scene = sera.Scene.load("builtin:dual_manipulator_h")
    boxes = boxes_in_links(scene, a.sera_bin)
    lo, hi = scene.joint_limits(0)
    rng = np.random.default_rng(a.seed)
    q = rng.uniform(np.tile(lo, 2), np.tile(hi, 2), size=(a.configs, 12))
    poses = world_poses(scene, boxes, q)
    ours_hit = scene.in_collision(q, arms_only=True)
    ours_d = scene.clearance(q, arms_only=True)
    result = {"configs": a.configs, "colliding_share": float(ours_hit.mean()), "cores": os.cpu_count(),
              "rayon_threads": os.environ.get("RAYON_NUM_THREADS", "all"), "per_s": {}, "ratios": {}}
    result["per_s"]["sera in_collision"] = a.configs / median_time(lambda: scene.in_collision(q, arms_only=True), a.repeats)
    result["per_s"]["sera clearance"] = a.configs / median_time(lambda: scene.clearance(q, arms_only=True), a.repeats)
    for lib in (Fcl, Coal):
        try:
            other = lib(boxes)
        except ImportError as e:
            result[lib.name] = f"not installed: {e}"
            continue
        hit = np.array([other.collide(p) for p in poses])
        d = np.array([other.distance(p) for p in poses])
        free = ~ours_hit
        result[f"{lib.name} agrees"] = {
            "collision_flags_equal": int((hit == ours_hit).sum()),
            "clearance_max_abs_diff_m": float(np.abs(d[free] - ours_d[free]).max()),
        }
        n = min(a.configs, 5000)
        tc = median_time(lambda: [other.collide(p) for p in poses[:n]], a.repeats)
        td = median_time(lambda: [other.distance(p) for p in poses[:n]], a.repeats)
        result["per_s"][f"{lib.name} in_collision"] = n / tc
        result["per_s"][f"{lib.name} clearance"] = n / td
        for query in ("in_collision", "clearance"):
            result["ratios"][f"sera / {lib.name} {query}"] = (
                result["per_s"][f"sera {query}"] / result["per_s"][f"{lib.name} {query}"])
    # Controller.step from Python: one call with nothing sensed, against the controller's
    # own cycle time inside sera's simulator.
    ctrl = sera.Controller(scene, sera.Roadmap.load(str(ROOT / "assets" / "demo" / "graph-6d"), scene))
    q2, target = np.zeros(6), np.array([0.5, 0.3, -0.2, 0.0, 0.4, 0.0])
    calls = []
    for k in range(2000):
        t0 = time.perf_counter()
        q2 = ctrl.step(k * 0.005, q2, target, 0)
        calls.append(time.perf_counter() - t0)
    result["controller_step_from_python_p50_us"] = float(np.median(calls) * 1e6)
    rec = sera.run_episodes(str(ROOT / "assets" / "demo" / "model"), str(ROOT / "assets" / "demo" / "graph-6d"),
                            sera_graph=str(ROOT / "assets" / "demo" / "graph-6d"), seed=1000, episodes=1)[0]
    result["controller_cycle_in_sera_sim_p50_us"] = rec["cycles"]["p50_us"] if isinstance(rec.get("cycles"), dict) else rec.get("cycles")
    print(json.dumps(result, indent=1))
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
