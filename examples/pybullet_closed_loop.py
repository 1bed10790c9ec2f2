#!/usr/bin/env python3
"""sera's controller driving arm_2 in PyBullet — a simulator sera did not write.

Both Manipulator-H arms are loaded from the URDF sera ships (their collision boxes are
sera's) at the scene's poses. arm_1 plays the scenario's behaviour (scripted parks or
random targets, drawn from the seed exactly as ``sera run`` draws them). arm_2 hears arm_1
only through its 42 face sensors, each read every 50 ms by a bundle of PyBullet ray casts
(``rayTestBatch``) filling its 15° cone, with sera's noise model; sera's Python
``Controller`` turns the readings into a setpoint every 5 ms, and arm_2 follows it by
PyBullet's position control (motor torques limited to the URDF's efforts, gravity on), so
what the controller is told of its own joints is what PyBullet measured. Contacts are
PyBullet's own (``getContactPoints``, penetration < 0).

Each scenario is also run in sera's own simulator (``sera.run_episodes``) and the two are
compared episode by episode.

    python examples/pybullet_closed_loop.py --trials 25 --seed 1000 --json pybullet.json

needs ``pip install pybullet numpy`` and the ``sera`` wheel (see the README's Python section).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as p

import sera

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "assets" / "robots" / "manipulator_h" / "manipulator_h.urdf"
REACHED_M = 0.010  # SPEC.md: a target is reached within 10 mm
JOINT_SPEED = 1.0  # rad/s, SPEC.md's execution speed
MOVING_RAD_S = 0.01 * JOINT_SPEED  # SPEC.md: arm_2 "moving" above 1 % of its limit
RAY_START_M = 0.001  # rays start 1 mm off the face, outside the sensor's own link
PROBE_M = 1e-4
DISAGREE_M = 0.02  # two noisy readings (σ = 3 mm each) of one surface differ by less (4.7σ)  # radius of the sphere that tests whether a sensor's origin is inside a body


def collision_only_urdf(tmp: Path) -> str:
    """The shipped URDF without its visual meshes (PyBullet needs only the collision boxes)."""
    text = re.sub(r"<visual>.*?</visual>", "", URDF.read_text(), flags=re.S)
    out = tmp / "manipulator_h_collision.urdf"
    out.write_text(text)
    return str(out)


def pose(m):
    """A 4×4 pose as PyBullet's (position, quaternion xyzw)."""
    m = np.asarray(m)
    r = m[:3, :3]
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    if w > 1e-6:
        x = (r[2, 1] - r[1, 2]) / (4 * w)
        y = (r[0, 2] - r[2, 0]) / (4 * w)
        z = (r[1, 0] - r[0, 1]) / (4 * w)
    else:  # a half turn: take the largest diagonal
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(max(0.0, 1.0 + r[i, i] - r[j, j] - r[k, k])) * 2.0
        q = [0.0, 0.0, 0.0]
        q[i] = s / 4
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        x, y, z = q
        w = (r[k, j] - r[j, k]) / s
    return list(m[:3, 3]), [x, y, z, w]


class World:
    """The scene in PyBullet: the table and both arms."""

    def __init__(self, scene: sera.Scene, dt: float, urdf: str):
        self.client = p.connect(p.DIRECT)
        p.setGravity(0, 0, -9.81, physicsClientId=self.client)
        p.setPhysicsEngineParameter(fixedTimeStep=dt, numSubSteps=4, physicsClientId=self.client)
        self.arms = []
        for i in range(2):
            pos, orn = pose(scene.base(i))
            body = p.loadURDF(urdf, pos, orn, useFixedBase=True, physicsClientId=self.client)
            names = {p.getJointInfo(body, j, physicsClientId=self.client)[1].decode(): j
                     for j in range(p.getNumJoints(body, physicsClientId=self.client))}
            joints = [names[n] for n in scene.joint_names(i)]
            links = {p.getJointInfo(body, j, physicsClientId=self.client)[12].decode(): j
                     for j in range(p.getNumJoints(body, physicsClientId=self.client))}
            self.arms.append({"body": body, "joints": joints, "links": links,
                              "efforts": [p.getJointInfo(body, j, physicsClientId=self.client)[10] for j in joints]})
        self.boxes = []
        for name, size, m in scene.boxes():
            pos, orn = pose(m)
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(np.asarray(size) / 2), physicsClientId=self.client)
            self.boxes.append(p.createMultiBody(0, shape, basePosition=pos, baseOrientation=orn, physicsClientId=self.client))
        # Each arm's first link stands on the table (SPEC.md: not a collision).
        self.base_links = {self.arms[i]["links"]["link1"] for i in range(2)}
        # A point probe: is a sensor's origin inside one of the bodies (its own arm's
        # neighbouring link boxes overlap at the joints)? Then it reads the blind zone.
        probe = p.createCollisionShape(p.GEOM_SPHERE, radius=PROBE_M, physicsClientId=self.client)
        self.probe = p.createMultiBody(0, probe, basePosition=[0, 0, -1], physicsClientId=self.client)
        p.setCollisionFilterGroupMask(self.probe, -1, 0, 0, physicsClientId=self.client)

    def nearest(self, origin, axis, half_angle, max_range, own):
        """The sensor model's exact part: the nearest point of each body to the sensor's
        origin (PyBullet's `getClosestPoints` from a point probe), when it lies inside the
        cone — the nearest surface there, which a bundle of rays can pass beside (a thin
        link). Returns (distance, (body, link)), (0, None) for an origin inside a body other
        than its own link, or (inf, None)."""
        p.resetBasePositionAndOrientation(self.probe, list(origin), [0, 0, 0, 1], physicsClientId=self.client)
        best, by = math.inf, None
        cos_a = math.cos(half_angle)
        for body in [a["body"] for a in self.arms] + self.boxes:
            for c in p.getClosestPoints(self.probe, body, max_range, physicsClientId=self.client):
                if (body, c[4]) == own:
                    continue
                # The probe's centre is inside when its surface is more than its radius in.
                if c[8] < -PROBE_M:
                    return 0.0, None
                v = np.array(c[6]) - origin
                d = float(np.linalg.norm(v))
                if 0.0 < d < best and v @ axis >= d * cos_a:
                    best, by = d, (body, c[4])
        return best, by

    def sense(self, frames, bundle, half_angle, max_range, own):
        """The noise-free range each sensor (world frames (N, 4, 4), boresight x) reads, as
        sera's sensor model defines it: the nearest surface inside its cone within
        `max_range` — the nearest point of a body when it is inside the cone, else the
        nearest hit of the cone's ray bundle (inf: nothing; 0: its origin inside another
        body) — and what it heard ((body, link) or None)."""
        origins = frames[:, :3, 3]
        dirs = np.einsum("nij,kj->nki", frames[:, :3, :3], bundle)
        starts = origins[:, None, :] + RAY_START_M * dirs
        ends = origins[:, None, :] + max_range * dirs
        hits = p.rayTestBatch(starts.reshape(-1, 3).tolist(), ends.reshape(-1, 3).tolist(),
                              numThreads=0, physicsClientId=self.client)
        length, k = max_range - RAY_START_M, len(bundle)
        dist, who = [], []
        for s in range(len(frames)):
            best, by = self.nearest(origins[s], frames[s, :3, 0], half_angle, max_range, own[s])
            if best == 0.0:
                dist.append(0.0)
                who.append(None)
                continue
            for r, h in enumerate(hits[s * k:(s + 1) * k]):
                if h[0] < 0 or h[2] >= 1.0:
                    continue
                d = RAY_START_M + h[2] * length
                if h[0] == self.arms[1]["body"]:
                    # Bullet's GJK ray cast reports a grazing ray's hit up to ~1 mm off the
                    # face, centimetres early along the ray: on arm_2's own boxes, whose exact
                    # echo sera's perception expects, take the exact ray–box entry instead (a
                    # ray that misses the box then hears nothing).
                    d = self.ray_box(origins[s], dirs[s, r], h[1])
                if d < best:
                    best, by = d, (h[0], h[1])
            dist.append(best)
            who.append(by)
        return dist, who

    def ray_box(self, origin, direction, link):
        """Exact distance along the ray to arm_2's `link` box (PyBullet's pose and size of
        it), or inf."""
        body = self.arms[1]["body"]
        (_, _, _, size, _, lpos, lorn), = p.getCollisionShapeData(body, link, physicsClientId=self.client)
        st = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=self.client)
        pos, orn = p.multiplyTransforms(st[0], st[1], lpos, lorn)
        rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        o, d = rot.T @ (origin - np.array(pos)), rot.T @ direction
        half = np.asarray(size) / 2
        t0, t1 = -math.inf, math.inf
        for a in range(3):
            if abs(d[a]) < 1e-12:
                if abs(o[a]) > half[a]:
                    return math.inf
                continue
            lo, hi = sorted(((-half[a] - o[a]) / d[a], (half[a] - o[a]) / d[a]))
            t0, t1 = max(t0, lo), min(t1, hi)
        # An origin inside or on the box (neighbouring boxes meet at the joints): the blind zone.
        return max(t0, 0.0) if t0 <= t1 and t1 > 0.0 else math.inf

    def set_joints(self, arm, q, qd=None):
        a = self.arms[arm]
        for k, j in enumerate(a["joints"]):
            p.resetJointState(a["body"], j, q[k], 0.0 if qd is None else qd[k], physicsClientId=self.client)

    def joints(self, arm):
        a = self.arms[arm]
        s = p.getJointStates(a["body"], a["joints"], physicsClientId=self.client)
        return np.array([x[0] for x in s]), np.array([x[1] for x in s])

    def command(self, arm, q, qd):
        """Position control toward `q` (feed-forward `qd`), torques capped at the URDF's
        efforts and joint rates at SPEC.md's 1 rad/s (without the cap the PD catching up
        on its lag drives the joints up to 1.4 rad/s)."""
        a = self.arms[arm]
        for k, j in enumerate(a["joints"]):
            p.setJointMotorControl2(a["body"], j, p.POSITION_CONTROL, targetPosition=q[k],
                                    targetVelocity=qd[k], force=a["efforts"][k], positionGain=0.3,
                                    velocityGain=1.0, maxVelocity=JOINT_SPEED, physicsClientId=self.client)

    def link_position(self, arm, link):
        a = self.arms[arm]
        return np.array(p.getLinkState(a["body"], a["links"][link], computeForwardKinematics=True,
                                       physicsClientId=self.client)[4])

    def contacts(self):
        """PyBullet's contacts with penetration: arm–arm, and arm_2 against the table."""
        a1, a2 = self.arms[0]["body"], self.arms[1]["body"]
        hits = [c for c in p.getContactPoints(a1, a2, physicsClientId=self.client) if c[8] < 0]
        for b in self.boxes:
            hits += [c for c in p.getContactPoints(a2, b, physicsClientId=self.client)
                     if c[8] < 0 and c[3] not in self.base_links]
        return hits

    def clearance(self):
        a1, a2 = self.arms[0]["body"], self.arms[1]["body"]
        pts = p.getClosestPoints(a1, a2, 1.0, physicsClientId=self.client)
        return min((c[8] for c in pts), default=1.0)

    def close(self):
        p.disconnect(self.client)


def link_name(world, arm, index):
    return next((n for n, j in world.arms[arm]["links"].items() if j == index), str(index))


def episode(scene, roadmap, urdf, seed, mode, behaviour, time_limit=20.0, arm2="position"):
    """One episode in PyBullet; its record. `arm2`: "position" (PyBullet's motors follow the
    reference; the controller is told the measured joints) or "kinematic" (arm_2 set to the
    reference each step, as sera's own simulator moves it: an ablation of the dynamics)."""
    sc = sera.Scenario(scene, seed, mode, behaviour, time_limit)
    dt = sc.dt
    world = World(scene, dt, urdf)
    ctrl = sera.Controller(scene, roadmap)
    model = ctrl.sensor_model()
    bundle = np.asarray(model["bundle"])  # the cone's rays as the sensor model specifies them
    period = max(1, round(model["period_s"] / dt))
    rng = np.random.default_rng(seed)
    # sera's own sensor model on the same true state, for the record only (never shown to
    # the controller): how often PyBullet's reading differs from what sera's would be.
    truth = sera.Sensors(scene, seed=seed)
    disagree, readings = 0, 0
    arm1 = sc.arm1()
    lo, hi = scene.joint_limits(1)
    end = scene.end_link(1)
    links_of = [link for _, link in ctrl.sensor_names()]
    own = [(world.arms[1]["body"], world.arms[1]["links"][link]) for link in links_of]
    q1, q2 = sc.q1_start, sc.q2_start
    world.set_joints(0, q1)
    world.set_joints(1, q2)
    ref = q2.copy()
    targets = sc.targets
    t, step, target, t0 = 0.0, 0, 0, 0.0
    speeds, heard_at = [], {}
    min_clear = math.inf
    outcome, contact = None, None
    while outcome is None:
        q1_next = arm1.step(q1, step, target)
        world.set_joints(0, q1_next, (q1_next - q1) / dt)
        q1 = q1_next
        q2, qd2 = world.joints(1)
        ranges = read = None
        if step % period == 0:
            frames = ctrl.sensor_frames(q2)
            dist, who = world.sense(frames, bundle, model["half_angle_rad"], model["max_range_m"], own)
            ranges = np.full(len(frames), np.nan)
            for s, d in enumerate(dist):
                if who[s] is not None and who[s][0] == world.arms[0]["body"]:
                    heard_at[link_name(world, 0, who[s][1])] = t
                if d < model["min_range_m"]:
                    ranges[s] = 0.0  # inside the blind zone (or inside another body)
                elif d < math.inf:
                    noisy = d + rng.normal(0.0, model["noise_sigma_m"])
                    ranges[s] = np.nan if noisy > model["max_range_m"] else max(noisy, model["min_range_m"])
            read = np.arange(len(frames))
            # At the k-th period exactly (sera's array keeps its own schedule of periods).
            _, theirs = truth.poll((step // period) * model["period_s"] + 1e-9, q1, q2)
            differ = np.isnan(ranges) != np.isnan(theirs)
            both = ~np.isnan(ranges) & ~np.isnan(theirs)
            differ[both] = np.abs(ranges[both] - theirs[both]) > DISAGREE_M
            disagree += int(differ.sum())
            readings += len(ranges)
        xyz, goal = targets[target]
        setpoint = ctrl.step(t, q2, goal, target, ranges, read)
        before = ref.copy()
        ref = np.clip(sera.move_toward(ref, setpoint, JOINT_SPEED * dt), lo, hi)
        # Hold the reference near the measured joints so that a blocked arm does not wind up.
        if arm2 == "kinematic":
            world.set_joints(1, ref, (ref - before) / dt)
        else:
            ref = np.clip(ref, q2 - 0.05, q2 + 0.05)
            world.command(1, ref, (ref - before) / dt)
        p.stepSimulation(physicsClientId=world.client)
        t += dt
        step += 1
        _, qd2 = world.joints(1)
        speeds = (speeds + [float(np.abs(qd2).max())])[-max(1, round(0.05 / dt)):]
        hits = world.contacts()
        if hits:
            c = hits[0]
            a = (link_name(world, 0, c[3]) if c[1] == world.arms[0]["body"] else "table")
            b = link_name(world, 1, c[4] if c[1] == world.arms[0]["body"] else c[3])
            contact = {"t_s": t, "arm_1": a, "arm_2": b,
                       "fault": "arm2_moving" if max(speeds) > MOVING_RAD_S else "arm1_into_stopped_arm2",
                       "penetration_m": -min(h[8] for h in hits),
                       "heard_before": a != "table" and heard_at.get(a, -math.inf) >= t - 0.5}
            outcome = "collision"
            break
        if step % 10 == 0:
            min_clear = min(min_clear, world.clearance())
        if np.linalg.norm(world.link_position(1, end) - xyz) <= REACHED_M:
            target, t0 = target + 1, t
            if target == len(targets):
                outcome = "success"
        elif t - t0 > sc.time_limit:
            outcome = "timeout"
    tel = ctrl.telemetry()
    world.close()
    return {"seed": seed, "mode": mode.upper(), "behaviour": behaviour, "outcome": outcome,
            "targets_reached": target, "targets": len(targets), "execution_s": t,
            "compute_s": tel["compute_s"], "t_total_s": t + tel["compute_s"],
            "replans": tel["replans"], "stops": tel["stops"], "min_clearance_m": min_clear,
            "contact": contact, "readings": readings,
            "readings_unlike_seras": disagree}


def summarise(rows, key):
    n = len(rows)
    ok = [r for r in rows if r["outcome"] == "success"]
    col = [r for r in rows if r["outcome"] == "collision"]
    return {"episodes": n, "success_pct": 100.0 * len(ok) / n if n else float("nan"),
            "collisions": len(col),
            "collisions_arm2_moving": sum(1 for r in col if (r.get("fault") or (r.get("contact") or {}).get("fault")) == "arm2_moving"),
            "timeouts": sum(1 for r in rows if r["outcome"] == "timeout"),
            "t_mean_s": float(np.mean([r[key] for r in ok])) if ok else float("nan")}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(ROOT / "assets" / "demo" / "model"))
    ap.add_argument("--graph", default=str(ROOT / "assets" / "demo" / "graph-6d"),
                    help="the roadmap sera plans on (Table 1's sera: the 6-D decoded roadmap)")
    ap.add_argument("--trials", type=int, default=25, help="seeds per mode and behaviour")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--modes", default="a,b")
    ap.add_argument("--behaviours", default="scripted,random")
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--arm2", choices=["position", "kinematic"], default="position",
                    help="arm_2 by PyBullet's position control, or set to the reference each step")
    ap.add_argument("--json", help="write every episode and the summary here")
    a = ap.parse_args(argv)
    if a.trials < 1:
        ap.error(f"--trials {a.trials}: at least 1")
    scene = sera.Scene.load("builtin:dual_manipulator_h")
    roadmap = sera.Roadmap.load(a.graph, scene)
    out = {"pybullet": p.getAPIVersion(), "episodes": [], "summary": {}}
    with tempfile.TemporaryDirectory() as tmp:
        urdf = collision_only_urdf(Path(tmp))
        for mode in a.modes.split(","):
            for behaviour in a.behaviours.split(","):
                theirs = sera.run_episodes(a.model, a.graph, mode=mode, behaviour=behaviour, seed=a.seed,
                                           episodes=a.trials, method="sera", sera_graph=a.graph,
                                           certify=True, time_limit=a.time_limit)
                for rec in theirs:
                    t0 = time.perf_counter()
                    ours = episode(scene, roadmap, urdf, rec["seed"], mode, behaviour, a.time_limit, a.arm2)
                    ours["wall_s"] = time.perf_counter() - t0
                    ours["certified"] = rec["certified"]
                    ours["sera_sim"] = {k: rec[k] for k in ("outcome", "targets_reached", "execution_s",
                                                            "t_total_s", "fault", "min_clearance_m", "stops",
                                                            "replans")}
                    out["episodes"].append(ours)
                    print(f"{mode.upper()} {behaviour:8} seed {rec['seed']}: pybullet {ours['outcome']:9} "
                          f"T {ours['t_total_s']:6.2f} s | sera's simulator {rec['outcome']:9} "
                          f"T {rec['t_total_s']:6.2f} s | readings unlike sera's {ours['readings_unlike_seras']}"
                          + (f" | contact {ours['contact']['arm_1']}–{ours['contact']['arm_2']} "
                             f"({ours['contact']['fault']})" if ours["contact"] else ""), flush=True)
    eps = out["episodes"]
    print("\n| mode | simulator | episodes (certified) | SR % | collisions (arm_2 moving) | timeouts | T s (successes) |")
    print("|---|---|---|---|---|---|---|")
    for mode in sorted({e["mode"] for e in eps}):
        rows = [e for e in eps if e["mode"] == mode]
        cert = sum(1 for e in rows if e["certified"])
        pb = summarise(rows, "t_total_s")
        ss = summarise([dict(e["sera_sim"], fault=e["sera_sim"]["fault"]) for e in rows], "t_total_s")
        same = sum(1 for e in rows if e["outcome"] == e["sera_sim"]["outcome"])
        share = sum(e["readings_unlike_seras"] for e in rows) / max(1, sum(e["readings"] for e in rows))
        out["summary"][mode] = {"pybullet": pb, "sera_sim": ss, "same_outcome": same, "certified": cert,
                                "readings_unlike_seras_share": share}
        for name, s in (("PyBullet", pb), ("sera's own", ss)):
            print(f"| {mode} | {name} | {s['episodes']} ({cert}) | {s['success_pct']:.1f} | "
                  f"{s['collisions']} ({s['collisions_arm2_moving']}) | {s['timeouts']} | {s['t_mean_s']:.2f} |")
        print(f"| {mode} | same outcome | {same} of {len(rows)} | | | | |")
        print(f"| {mode} | PyBullet readings unlike sera's model's | {100 * share:.2f} % | | | | |")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
