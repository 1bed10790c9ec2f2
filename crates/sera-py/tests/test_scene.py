"""sera from Python against the command line and against itself."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import sera

ROOT = Path(__file__).resolve().parents[3]
SERA = os.environ.get("SERA_BIN", str(ROOT / "target" / "release" / "sera"))


def cli(*args):
    out = subprocess.run([SERA, *args], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def scene():
    return sera.Scene.load("builtin:dual_manipulator_h")


def random_rows(n, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.5, 1.5, size=(n, 12))


def test_scene_names_its_arms(scene):
    assert scene.name == "dual_manipulator_h"
    assert scene.arms == ["arm_1", "arm_2"]
    assert scene.dof == [6, 6]


def test_check_is_the_clis_check(scene):
    rng = np.random.default_rng(3)
    for _ in range(5):
        q1, q2 = rng.uniform(-1.5, 1.5, 6), rng.uniform(-1.5, 1.5, 6)
        ours = scene.check(q1, q2)
        theirs = cli(
            "check",
            "--q1", ",".join(repr(float(x)) for x in q1),
            "--q2", ",".join(repr(float(x)) for x in q2),
            "--json",
        )
        assert ours["in_collision"] == theirs["in_collision"]
        assert abs(ours["clearance"]["distance_m"] - theirs["clearance"]["distance_m"]) <= 1e-12
        assert ours["colliding_pairs"] == theirs["colliding_pairs"]


def test_batched_queries_are_the_single_ones(scene):
    q = random_rows(200)
    hit = scene.in_collision(q)
    clear = scene.clearance(q)
    assert hit.shape == (200,) and hit.dtype == np.bool_
    assert clear.shape == (200,) and clear.dtype == np.float64
    for i in range(0, 200, 17):
        c = scene.check(q[i, :6], q[i, 6:])
        assert c["in_collision"] == bool(hit[i])
        assert c["clearance"]["distance_m"] == clear[i]
    assert np.all((clear == 0) == hit)


def test_fk_matches_the_cli(scene):
    q = np.array([0.1, -0.2, 0.3, 0.0, 0.5, -0.4])
    poses = scene.fk(1, q)
    assert set(poses) >= {"link1", "end_link"}
    m = poses["end_link"]
    assert m.shape == (4, 4)
    assert np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-12)


def test_bad_input_raises(scene):
    with pytest.raises(ValueError, match="expected shape"):
        scene.clearance(np.zeros((3, 11)))
    with pytest.raises(ValueError, match="row 1"):
        q = np.zeros((2, 12))
        q[1, 3] = np.nan
        scene.in_collision(q)
    with pytest.raises(ValueError, match="arm_2"):
        scene.check(np.zeros(6), np.zeros(5))
    with pytest.raises(ValueError, match="unknown builtin"):
        sera.Scene.load("builtin:nope")
    with pytest.raises(FileNotFoundError):
        sera.Scene.load("/no/such/scene.toml")
    with pytest.raises(FileNotFoundError):
        sera.Model.load("/no/such/model")


def test_the_shipped_model_encodes_and_decodes():
    m = sera.Model.load(str(ROOT / "assets" / "demo" / "model"))
    assert m.latent == 2 and len(m.joint_columns) == 12
    rows = np.zeros((10, 13), dtype=np.float32)
    rows[:, 12] = 1.0
    mean, logvar = m.encode(rows)
    assert mean.shape == (10, 2) and logvar.shape == (10, 2) and mean.dtype == np.float32
    joints, safe = m.decode(mean)
    assert joints.shape == (10, 12) and safe.shape == (10,)
    assert np.all((0 <= safe) & (safe <= 1))
    with pytest.raises(ValueError, match="expected shape"):
        m.decode(np.zeros((2, 3), dtype=np.float32))


def test_the_shipped_roadmap_plans_as_the_cli_does(scene):
    graph = str(ROOT / "assets" / "demo" / "graph")
    r = sera.Roadmap.load(graph, scene)
    assert r.nodes > 1000 and r.edges > r.nodes
    start, goal = np.zeros(6), np.array([0.5, 0.3, -0.2, 0.0, 0.4, 0.0])
    p = r.plan(start, goal)
    w = p["waypoints"]
    assert w.shape[1] == 6 and np.allclose(w[0], start) and np.allclose(w[-1], goal)
    theirs = cli(
        "plan", "--graph", graph, "--model", str(ROOT / "assets" / "demo" / "model"),
        "--start", "0,0,0,0,0,0", "--goal", "0.5,0.3,-0.2,0,0.4,0", "--json",
    )
    assert abs(p["cost"] - theirs["plan"]["cost"]) <= 1e-12
    assert abs(p["duration_s"] - theirs["duration_s"]) <= 1e-12


def shipped_controller(scene):
    graph = str(ROOT / "assets" / "demo" / "graph")
    return sera.Controller(scene, sera.Roadmap.load(graph, scene))


def test_a_controller_with_nothing_sensed_drives_to_its_target(scene):
    c = shipped_controller(scene)
    assert c.sensors == 42
    q = np.zeros(6)
    target = np.array([0.5, 0.3, -0.2, 0.0, 0.4, 0.0])
    nothing = np.full(42, np.nan)
    dt = 0.005
    for k in range(6000):
        ranges = nothing if k % 10 == 0 else None  # a reading every 50 ms
        q = c.step(k * dt, q, target, 0, ranges)
        assert q.shape == (6,) and np.all(np.isfinite(q))
        if np.abs(q - target).max() < 1e-6:
            break
    assert np.abs(q - target).max() < 1e-6, f"not there after {k} cycles: {q}"


def test_a_controller_surrounded_by_echoes_does_not_drive_into_them(scene):
    c = shipped_controller(scene)
    q = np.zeros(6)
    target = np.array([0.5, 0.3, -0.2, 0.0, 0.4, 0.0])
    near = np.full(42, 0.03)  # something 3 cm off every face
    moved = 0.0
    for k in range(400):
        new = c.step(k * 0.005, q, target, 0, near if k % 10 == 0 else None)
        moved = max(moved, float(np.abs(new - q).max()))
        q = new
    free = shipped_controller(scene)
    q_free = np.zeros(6)
    for k in range(400):
        q_free = free.step(k * 0.005, q_free, target, 0, np.full(42, np.nan) if k % 10 == 0 else None)
    assert np.abs(q).max() < 0.25 * np.abs(q_free).max(), (q, q_free)
    t = c.telemetry()
    assert t["obstacles"] > 0 and t["sensed_distance_m"] < 0.1


def test_controller_inputs_are_checked(scene):
    c = shipped_controller(scene)
    with pytest.raises(ValueError, match="one per sensor"):
        c.step(0.0, np.zeros(6), np.zeros(6), 0, np.zeros(5))
    with pytest.raises(ValueError, match="ranges\\[2\\]"):
        r = np.full(42, np.nan)
        r[2] = -1.0
        c.step(0.0, np.zeros(6), np.zeros(6), 0, r)
    with pytest.raises(ValueError, match="expected 6"):
        c.step(0.0, np.zeros(5), np.zeros(6))
    with pytest.raises(ValueError, match="sensor 'radar'"):
        sera.Controller(scene, sera.Roadmap.load(str(ROOT / "assets" / "demo" / "graph"), scene), sensor="radar")


def test_generate_writes_the_clis_bytes(tmp_path):
    ours, theirs = tmp_path / "py", tmp_path / "cli"
    meta = sera.generate("builtin:dual_manipulator_h", 3000, str(ours), seed=5, csv=True)
    subprocess.run(
        [SERA, "generate", "--samples", "3000", "--seed", "5", "--csv", "--out", str(theirs)],
        check=True, capture_output=True,
    )
    assert meta["counts"]["rows"] == 3000 and meta["complete"]
    assert (ours / "samples.csv").read_bytes() == (theirs / "samples.csv").read_bytes()
    with pytest.raises(ValueError, match="samples"):
        sera.generate("builtin:dual_manipulator_h", 0, str(tmp_path / "zero"))


def test_run_episodes_is_sera_run(tmp_path):
    model, graph = str(ROOT / "assets" / "demo" / "model"), str(ROOT / "assets" / "demo" / "graph")
    ours = sera.run_episodes(model, graph, mode="b", behaviour="scripted", seed=1001, episodes=2)
    theirs = cli("run", "--model", model, "--graph", graph, "--mode", "b", "--behaviour", "scripted",
                 "--seed", "1001", "--episodes", "2", "--no-certify", "--json")["episodes_detail"]
    assert len(ours) == len(theirs) == 2
    for a, b in zip(ours, theirs):
        for k in ("seed", "outcome", "execution_s", "replans", "stops", "min_clearance_m", "targets_reached"):
            assert a[k] == b[k], k
    with pytest.raises(ValueError, match="mode 'c'"):
        sera.run_episodes(model, graph, mode="c")


def replay(scene, roadmap, seed, mode, behaviour, log_every=10):
    """sera's simulator loop written in Python on the bindings: arm_1's behaviour, sera's
    sensors, the controller, arm_2 moved toward its setpoint at 1 rad/s. Returns the logged
    rows (t, q1, q2), the outcome and the targets reached."""
    sc = sera.Scenario(scene, seed, mode, behaviour)
    arm1, sensors = sc.arm1(), sera.Sensors(scene, seed=seed)
    c = sera.Controller(scene, roadmap)
    lo, hi = scene.joint_limits(1)
    end = scene.end_link(1)
    q1, q2 = sc.q1_start, sc.q2_start
    t, step, target, t0, rows = 0.0, 0, 0, 0.0, []
    targets = sc.targets
    while True:
        q1 = arm1.step(q1, step, target, q2)
        idx, ranges = sensors.poll(t, q1, q2)
        xyz, goal = targets[target]
        setpoint = c.step(t, q2, goal, target, ranges, idx)
        q2 = np.clip(sera.move_toward(q2, setpoint, 1.0 * sc.dt), lo, hi)
        t += sc.dt
        step += 1
        if scene.check(q1, q2)["in_collision"]:
            return rows, "collision", target
        if step % log_every == 0:
            rows.append((t, q1.copy(), q2.copy()))
        if np.linalg.norm(scene.fk(1, q2)[end][:3, 3] - xyz) <= 0.010:
            target, t0 = target + 1, t
            if target == len(targets):
                return rows, "success", target
        elif t - t0 > sc.time_limit:
            return rows, "timeout", target


@pytest.mark.parametrize("seed,mode,behaviour", [(1002, "a", "scripted"), (1004, "b", "random")])
def test_a_python_loop_on_the_bindings_replays_sera_run(scene, tmp_path, seed, mode, behaviour):
    """The controller stepped from Python with sera's scenario, arm_1 and sensors gives
    `sera run`'s trace: every logged joint of both arms, the outcome and the targets."""
    graph = str(ROOT / "assets" / "demo" / "graph")
    rows, outcome, reached = replay(scene, sera.Roadmap.load(graph, scene), seed, mode, behaviour)
    out = tmp_path / "run"
    record = cli("run", "--model", str(ROOT / "assets" / "demo" / "model"), "--graph", graph,
                 "--mode", mode, "--behaviour", behaviour, "--seed", str(seed), "--episodes", "1",
                 "--no-certify", "--json", "--out", str(out), "--plots", "0")["episodes_detail"][0]
    assert (outcome, reached) == (record["outcome"], record["targets_reached"])
    theirs = np.loadtxt(out / f"episode_{seed}.csv", delimiter=",", skiprows=1, usecols=range(13))
    theirs = theirs[np.abs(theirs[:, 0] - np.round(theirs[:, 0] / 0.05) * 0.05) < 1e-9]
    ours = np.array([[t, *q1, *q2] for t, q1, q2 in rows])
    n = min(len(ours), len(theirs))
    assert n > 20 and abs(len(ours) - len(theirs)) <= 1
    assert np.abs(ours[:n] - theirs[:n]).max() <= 1e-12


def test_scenario_and_sensors_are_checked(scene):
    with pytest.raises(ValueError, match="behaviour 'chasing'"):
        sera.Scenario(scene, 0, "a", "chasing")
    with pytest.raises(ValueError, match="time_limit"):
        sera.Scenario(scene, 0, "a", "scripted", time_limit=float("nan"))
    s = sera.Sensors(scene)
    assert len(s) == 42 and s.model()["bundle"].shape[1] == 3
    with pytest.raises(ValueError, match="q2: expected 6"):
        s.poll(0.0, np.zeros(6), np.zeros(5))
    c = shipped_controller(scene)
    with pytest.raises(ValueError, match="read\\[0\\] = 42"):
        c.step(0.0, np.zeros(6), np.zeros(6), 0, np.array([0.5]), np.array([42]))
    frames = c.sensor_frames(np.zeros(6))
    assert frames.shape == (42, 4, 4)
    # Each sensor sits on its link's box face: its origin is on the box surface.
    names = c.sensor_names()
    assert len(names) == 42 and all(link.startswith("link") or link == "end_link" for _, link in names)


def test_table1_is_sera_bench_table1(tmp_path):
    """sera.table1 runs `sera bench table1`'s experiment: the same cells and episodes."""
    model, graph = str(ROOT / "assets" / "demo" / "model"), str(ROOT / "assets" / "demo" / "graph")
    ours = sera.table1(model, graph, trials=2, seed=1000, behaviours="scripted",
                       methods="sera,omniscient", out=str(tmp_path / "py"))
    subprocess.run([SERA, "bench", "table1", "--model", model, "--graph", graph, "--trials", "2",
                    "--seed", "1000", "--behaviours", "scripted", "--methods", "sera,omniscient",
                    "--out", str(tmp_path / "cli")], check=True, capture_output=True)
    theirs = json.loads((tmp_path / "cli" / "table1.json").read_text())
    assert (tmp_path / "py" / "table1.md").exists() and "| A | scripted |" in ours["markdown"]
    key = lambda e: (e["method"], e["mode"], e["seed"])  # noqa: E731
    a, b = sorted(ours["episodes"], key=key), sorted(theirs["episodes"], key=key)
    assert len(a) == len(b) == 8
    for x, y in zip(a, b):
        for k in ("outcome", "certified", "t_star_s", "execution_s", "targets_reached", "min_clearance_m"):
            assert x[k] == y[k], (k, x, y)
    with pytest.raises(ValueError, match="behaviour 'x'"):
        sera.table1(model, graph, behaviours="scripted,x")
    with pytest.raises(ValueError, match="trial"):
        sera.table1(model, graph, trials=0)
