//! The space-time layer against dense sampling (the truth it claims to bound):
//! - a timed motion called free keeps the margin at every millisecond, against arm_1 going
//!   on along its line, and against sensed points growing at their approach speeds;
//! - every motion of a plan the search finds keeps its margin at the times the plan makes
//!   it, and the plan's times are its motions' full-speed times;
//! - a speed the governor allows keeps the margin along the braking motion, if arm_1 goes
//!   on and if it stops at any moment between its last message and the next cycle;
//! - the field computed a few nodes per cycle is the field computed at once.

use std::sync::OnceLock;

use nalgebra::Point3;
use proptest::prelude::*;
use sera_graph::roadmap::max_joint_change;
use sera_graph::Roadmap;
use sera_scene::{PairMask, QueryContext, Scene, ADAPTIVE, OTHER};
use sera_sim::spacetime::{
    govern_track, Belief, FieldJob, Found, Graph, Limits, PointObs, Probe, Search, SearchInputs,
};
use sera_sim::{ArmTrack, JointState};

fn scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| Scene::builtin("dual_manipulator_h").unwrap())
}

fn solo() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| scene().only_arm(ADAPTIVE).unwrap())
}

fn roadmap() -> &'static Roadmap {
    static R: OnceLock<Roadmap> = OnceLock::new();
    R.get_or_init(|| {
        let p = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/demo/graph-6d/roadmap.safetensors");
        Roadmap::load(&p).unwrap()
    })
}

/// arm_1 seen at `q` (stamp 0.1) after `q - v·0.01` (stamp 0.09): moving at `v`.
fn track(q: &[f64], v: &[f64]) -> ArmTrack {
    let mut t = ArmTrack::new(scene(), OTHER);
    t.update(&[
        JointState {
            stamp: 0.09,
            q: q.iter().zip(v).map(|(a, b)| a - 0.01 * b).collect(),
        },
        JointState {
            stamp: 0.1,
            q: q.to_vec(),
        },
    ]);
    t
}

/// The true clearance (arm_1 as predicted, less the prediction's growth) at `t`.
fn truth(track: &ArmTrack, now: f64, q2: &[f64], t: f64) -> f64 {
    let mut q1 = Vec::new();
    track.predict(now, t, &mut q1);
    QueryContext::new(scene())
        .clearance_with(&[&q1, q2], PairMask::ARM_ARM)
        .distance_m
        - track.growth(now, t)
}

/// Sensed points from `(x, y, z, r0, v_h)`, seen at `seen` and growing until `until`.
fn sensed(p: &[(f64, f64, f64, f64, f64)], seen: f64, until: f64) -> Vec<PointObs> {
    p.iter()
        .map(|&(x, y, z, r0, v_h)| PointObs {
            p: Point3::new(x, y, z),
            r0,
            v_h,
            seen,
            until,
        })
        .collect()
}

fn joints(lo: f64, hi: f64) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(lo..hi, 6)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn a_timed_motion_called_free_keeps_the_margin_every_millisecond(
        q1 in joints(-0.8, 0.8),
        v in joints(-1.0, 1.0),
        a in joints(-0.9, 0.9),
        b in joints(-0.9, 0.9),
        margin in 0.0..0.06f64,
    ) {
        let (tr, now) = (track(&q1, &v), 0.1);
        let belief = Belief::Arm { track: tr.clone(), now };
        let mut probe = Probe::new(scene(), solo(), ADAPTIVE);
        let (t0, t1) = (0.15, 0.15 + max_joint_change(&a, &b));
        if probe.timed_free(&belief, &a, &b, t0, t1, margin) {
            let n = ((t1 - t0) / 1e-3).ceil().max(1.0) as usize;
            for k in 0..=n {
                let s = k as f64 / n as f64;
                let q: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + s * (y - x)).collect();
                let c = truth(&tr, now, &q, t0 + s * (t1 - t0));
                prop_assert!(c >= margin - 1e-4, "at {s}: {c} < {margin}");
            }
        }
    }

    #[test]
    fn a_motion_called_free_of_growing_points_keeps_the_margin(
        a in joints(-0.9, 0.9),
        b in joints(-0.9, 0.9),
        p in prop::collection::vec((0.1..0.6f64, -0.3..0.3f64, 0.0..0.4f64, 0.0..0.05f64, 0.0..0.4f64), 1..6),
    ) {
        let points: Vec<PointObs> = sensed(&p, 0.0, 0.3);
        let belief = Belief::Points { points: points.clone() };
        let mut probe = Probe::new(scene(), solo(), ADAPTIVE);
        let (t0, t1) = (0.0, max_joint_change(&a, &b));
        if probe.timed_free(&belief, &a, &b, t0, t1, 0.02) {
            let mut ctx = QueryContext::new(solo());
            let n = ((t1 - t0) / 1e-3).ceil().max(1.0) as usize;
            for k in 0..=n {
                let s = k as f64 / n as f64;
                let t = t0 + s * (t1 - t0);
                let q: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + s * (y - x)).collect();
                ctx.set_configuration(&[&q]);
                for o in &points {
                    let d = (0..solo().bodies.len())
                        .filter(|&i| matches!(solo().bodies[i].owner, sera_scene::Owner::Arm { .. }))
                        .map(|i| ctx.body_point_distance(i, &o.p))
                        .fold(f64::INFINITY, f64::min);
                    let need = 0.02 + o.r0 + o.v_h * t.clamp(0.0, 0.3);
                    prop_assert!(d >= need - 1e-4, "at {s}: {d} < {need}");
                }
            }
        }
    }

    #[test]
    fn a_motion_called_free_of_a_guarded_belief_keeps_the_margin_from_the_arm_and_the_points(
        q1 in joints(-1.2, 1.2),
        v in joints(-1.0, 1.0),
        a in joints(-0.9, 0.9),
        b in joints(-0.9, 0.9),
        p in prop::collection::vec((0.1..0.6f64, -0.3..0.3f64, 0.0..0.4f64, 0.0..0.05f64, 0.0..0.4f64), 0..4),
    ) {
        let (tr, now) = (track(&q1, &v), 0.1);
        let points: Vec<PointObs> = sensed(&p, 0.1, 0.4);
        let belief = Belief::Guarded { points: points.clone(), track: tr.clone(), now };
        let mut probe = Probe::new(scene(), solo(), ADAPTIVE);
        let (t0, t1) = (0.15, 0.15 + max_joint_change(&a, &b));
        let margin = 0.02;
        // The union's clearance is the nearer of its two parts.
        let arm_only = probe.clearance(&Belief::Arm { track: tr.clone(), now }, &a, t0);
        let points_only = probe.clearance(&Belief::Points { points: points.clone() }, &a, t0);
        let both = probe.clearance(&belief, &a, t0);
        prop_assert!((both - arm_only.min(points_only)).abs() < 1e-12);
        if probe.timed_free(&belief, &a, &b, t0, t1, margin) {
            let mut ctx = QueryContext::new(solo());
            let n = ((t1 - t0) / 1e-3).ceil().max(1.0) as usize;
            for k in 0..=n {
                let s = k as f64 / n as f64;
                let t = t0 + s * (t1 - t0);
                let q: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + s * (y - x)).collect();
                let c = truth(&tr, now, &q, t);
                prop_assert!(c >= margin - 1e-4, "arm at {s}: {c} < {margin}");
                ctx.set_configuration(&[&q]);
                for o in &points {
                    let d = (0..solo().bodies.len())
                        .filter(|&i| matches!(solo().bodies[i].owner, sera_scene::Owner::Arm { .. }))
                        .map(|i| ctx.body_point_distance(i, &o.p))
                        .fold(f64::INFINITY, f64::min);
                    let need = margin + o.radius(t);
                    prop_assert!(d >= need - 1e-4, "point at {s}: {d} < {need}");
                }
            }
        }
    }

    #[test]
    fn a_speed_the_governor_allows_keeps_the_margin_while_braking(
        q1 in joints(-0.6, 0.6),
        v in joints(-1.0, 1.0),
        q in joints(-0.6, 0.6),
        to in joints(-0.6, 0.6),
        stale in prop::sample::select(vec![0.0, 0.02]),
    ) {
        let (tr, now) = (track(&q1, &v), 0.1 + stale);
        let lim = Limits { speed: 1.0, accel: 2.0, dt: 0.005, margin: 0.02, staleness: stale };
        let mut probe = Probe::new(scene(), solo(), ADAPTIVE);
        let g = govern_track(&mut probe, &tr, now, &q, &to, &lim);
        let belief = Belief::Arm { track: tr.clone(), now };
        let standing = probe.clearance(&belief, &q, now);
        // Moving on is allowed without the margin only to get out of the way: not here.
        prop_assume!(g.scale > 0.0 && !g.escaping && standing > lim.margin);
        let m = to.iter().zip(&q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        prop_assume!(m > 1e-9);
        let u: Vec<f64> = to.iter().zip(&q).map(|(a, b)| (a - b) / m).collect();
        let omega = g.scale * lim.speed;
        let t_r = lim.dt + lim.staleness;
        let t_h = t_r + lim.speed / lim.accel;
        // arm_1 going on, or stopping at any of these moments (last message .. next cycle).
        let stamp = tr.stamp().unwrap();
        let stops: Vec<Option<f64>> = std::iter::once(None)
            .chain((0..=4).map(|k| Some(stamp + (now + lim.dt - stamp) * k as f64 / 4.0)))
            .collect();
        let n = (t_h / 1e-3).ceil() as usize;
        for stop in stops {
            for k in 0..=n {
                let tau = t_h * k as f64 / n as f64;
                let theta = if tau <= t_r {
                    omega * tau
                } else {
                    let x = (tau - t_r).min(omega / lim.accel);
                    omega * t_r + omega * x - 0.5 * lim.accel * x * x
                };
                let q2: Vec<f64> = q.iter().zip(&u).map(|(a, d)| a + d * theta).collect();
                let mut q1t = Vec::new();
                let t = match stop { Some(s) => (now + tau).min(s), None => now + tau };
                tr.predict(now, t, &mut q1t);
                let c = QueryContext::new(scene()).clearance_with(&[&q1t, &q2], PairMask::ARM_ARM).distance_m
                    - tr.growth(now, t);
                prop_assert!(c >= lim.margin - 2e-3, "stop {stop:?} at {tau}: {c}");
            }
        }
    }
}

/// The goal's entries (its 16 nearest nodes that reach it straight, with their time at
/// 1 rad/s) and the static time-to-goal field they give.
fn goal_field(graph: &Graph, probe: &mut Probe, goal: &[f64]) -> (Vec<(u32, f64)>, Vec<f64>) {
    let map = roadmap();
    let entries: Vec<(u32, f64)> = Graph::nearest(map, goal, 16)
        .into_iter()
        .filter(|&(_, i)| probe.static_free(&map.nodes[i as usize].q, goal))
        .map(|(d, i)| (i, d))
        .collect();
    let field = graph.time_field(&entries, 1.0);
    (entries, field)
}

#[test]
fn every_motion_of_a_found_plan_keeps_its_margin_at_its_times() {
    let map = roadmap();
    let graph = Graph::new(map);
    let mut found = 0;
    for seed in 0..12u64 {
        let sc = sera_sim::generate(
            scene(),
            seed,
            sera_sim::Mode::A,
            sera_sim::Behaviour::Scripted,
        );
        let goal = sc.arm2_targets[0].1.clone();
        let mut probe = Probe::new(scene(), solo(), ADAPTIVE);
        let (entries, field) = goal_field(&graph, &mut probe, &goal);
        // arm_1 at its park, across arm_2's straight leg, leaving it at 0.3 rad/s.
        let v: Vec<f64> = sc
            .q1_start
            .iter()
            .zip(&sc.arm1_targets[0])
            .map(|(a, b)| a - b)
            .collect();
        let m = v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let v: Vec<f64> = v.iter().map(|x| 0.3 * x / m).collect();
        let tr = track(&sc.arm1_targets[0], &v);
        let belief = Belief::Arm {
            track: tr.clone(),
            now: 0.1,
        };
        let inputs = SearchInputs {
            roadmap: map,
            graph: &graph,
            field: &field,
            goal_in: &entries,
            speed: 1.0,
            direct: true,
            first_step: None,
        };
        let margin = 0.04;
        let clear = probe.clearance(&belief, &sc.q2_start, 0.1);
        let mut s = Search::new(
            belief.clone(),
            &sc.q2_start,
            0.1,
            &goal,
            margin,
            clear,
            map.nodes.len(),
        );
        let plan = loop {
            match s.resume(&mut probe, &inputs, 500) {
                Found::Paused => continue,
                Found::Plan(p) => break Some(p),
                Found::Partial(_) | Found::NoWay => break None,
            }
        };
        // arm_1 coming at full speed may leave no way from here within the prediction.
        let Some(plan) = plan else { continue };
        let margin = margin.min(0.9 * clear);
        found += 1;
        assert_eq!(plan.wps.first().unwrap().q, sc.q2_start);
        assert_eq!(plan.wps.last().unwrap().q, goal);
        let solo_ctx = &mut QueryContext::new(solo());
        for w in plan.wps.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            // Full speed between waypoints; waiting only at them.
            assert!((b.arrive - a.depart - max_joint_change(&a.q, &b.q)).abs() < 1e-9);
            assert!(a.depart >= a.arrive - 1e-12);
            // Free of the table and itself.
            assert!(solo_ctx
                .swept_check(&[&a.q], &[&b.q], PairMask::ALL, &Default::default())
                .is_free());
            // The margin at every millisecond of the motion (and of the wait before it).
            let n = ((b.arrive - a.arrive) / 1e-3).ceil().max(1.0) as usize;
            for k in 0..=n {
                let t = a.arrive + (b.arrive - a.arrive) * k as f64 / n as f64;
                let s = if t <= a.depart {
                    0.0
                } else {
                    (t - a.depart) / (b.arrive - a.depart).max(1e-12)
                };
                let q: Vec<f64> = a.q.iter().zip(&b.q).map(|(x, y)| x + s * (y - x)).collect();
                let c = truth(&tr, 0.1, &q, t);
                assert!(c >= margin - 1e-4, "seed {seed}: {c} at {t}");
            }
        }
    }
    assert!(found >= 8, "{found} of 12");
}

#[test]
fn a_search_run_in_small_chunks_finds_the_plan_run_at_once() {
    // Budgets smaller than one straight motion to the goal costs (a hull scene's, or the
    // remains of a busy cycle): the search must still go on, and find what it finds at once.
    let map = roadmap();
    let graph = Graph::new(map);
    let mut compared = 0;
    for seed in 0..6u64 {
        let sc = sera_sim::generate(
            scene(),
            seed,
            sera_sim::Mode::A,
            sera_sim::Behaviour::Random,
        );
        let goal = sc.arm2_targets[0].1.clone();
        let mut probe = Probe::new(scene(), solo(), ADAPTIVE);
        let (entries, field) = goal_field(&graph, &mut probe, &goal);
        let belief = Belief::Arm {
            track: track(&sc.q1_start, &[0.0; 6]),
            now: 0.0,
        };
        let inputs = SearchInputs {
            roadmap: map,
            graph: &graph,
            field: &field,
            goal_in: &entries,
            speed: 1.0,
            direct: true,
            first_step: None,
        };
        let clear = probe.clearance(&belief, &sc.q2_start, 0.0);
        let run = |probe: &mut Probe, budget: usize| {
            let mut s = Search::new(
                belief.clone(),
                &sc.q2_start,
                0.0,
                &goal,
                0.04,
                clear,
                map.nodes.len(),
            );
            for _ in 0..200_000 {
                match s.resume(probe, &inputs, budget) {
                    Found::Paused => continue,
                    other => return Some(other),
                }
            }
            None
        };
        let whole = run(&mut probe, usize::MAX).expect("at once");
        let chunked = run(&mut probe, 5).unwrap_or_else(|| panic!("seed {seed}: paused for ever"));
        assert_eq!(whole, chunked, "seed {seed}");
        compared += 1;
    }
    assert_eq!(compared, 6);
}

#[test]
fn a_field_built_a_few_nodes_a_cycle_is_the_field_built_at_once() {
    let map = roadmap();
    let graph = Graph::new(map);
    let entries = [(3u32, 0.2), (40, 0.5), (41, 0.1)];
    let whole = graph.time_field(&entries, 1.0);
    let mut job = FieldJob::new(map.nodes.len(), &entries);
    let mut cycles = 0;
    while !job.run(&graph, 1.0, 17) {
        cycles += 1;
    }
    assert!(cycles > 10);
    assert_eq!(job.field, whole);
    assert!(whole.iter().filter(|f| f.is_finite()).count() > map.nodes.len() / 2);
}

#[test]
fn a_later_belief_agrees_while_arm_1_keeps_to_its_line() {
    let q1 = [0.1, -0.2, 0.3, 0.0, 0.2, 0.0];
    let v = [0.5, 0.2, 0.0, 0.0, 0.0, 0.0];
    let a = track(&q1, &v);
    let mut b = a.clone();
    // The next message, on the same line.
    b.update(&[JointState {
        stamp: 0.11,
        q: q1.iter().zip(&v).map(|(x, y)| x + 0.01 * y).collect(),
    }]);
    let (ba, bb) = (
        Belief::Arm {
            track: a.clone(),
            now: 0.1,
        },
        Belief::Arm {
            track: b.clone(),
            now: 0.11,
        },
    );
    assert!(ba.agrees(&bb, 0.11));
    // Turned off its line: no longer.
    let mut c = b.clone();
    c.update(&[JointState {
        stamp: 0.12,
        q: q1
            .iter()
            .zip(&v)
            .map(|(x, y)| x + 0.02 * y)
            .chain([])
            .enumerate()
            .map(|(i, x)| if i == 2 { x + 0.01 } else { x })
            .collect(),
    }]);
    assert!(!ba.agrees(
        &Belief::Arm {
            track: c,
            now: 0.12
        },
        0.12
    ));
}

/// arm_1 standing at `q1`, grown by `over` more than its gap to arm_2 at `q`: arm_2 stands
/// inside what arm_1 may occupy (an estimate's pad over where arm_2 is, untouched).
fn grown_over(q1: &[f64], q: &[f64], over: f64) -> Option<ArmTrack> {
    let gap = QueryContext::new(scene())
        .clearance_with(&[q1, q], PairMask::ARM_ARM)
        .distance_m;
    (gap > 0.0).then(|| {
        let mut tr = ArmTrack::new(scene(), OTHER);
        tr.set(0.1, q1, &[0.0; 6], gap + over);
        tr
    })
}

const INSIDE_LIMITS: Limits = Limits {
    speed: 1.0,
    accel: 2.0,
    dt: 0.005,
    margin: 0.02,
    staleness: 0.0,
};

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn inside_a_grown_arm_1_the_governor_lets_arm_2_move_only_out(
        q1 in joints(-0.6, 0.6),
        q in joints(-0.6, 0.6),
        to in joints(-0.6, 0.6),
        over in 0.001..0.05f64,
    ) {
        let tr = grown_over(&q1, &q, over);
        prop_assume!(tr.is_some());
        let tr = tr.unwrap();
        let now = 0.1;
        let mut probe = Probe::new(scene(), solo(), ADAPTIVE);
        let g = govern_track(&mut probe, &tr, now, &q, &to, &INSIDE_LIMITS);
        prop_assert!((g.clearance + over).abs() < 1e-9, "{} vs -{over}", g.clearance);
        let m = max_joint_change(&q, &to);
        prop_assume!(g.scale > 0.0 && m > 1e-9);
        // Moved on at full speed, every 5 ms of the next half second is further out than
        // arm_2 stands now (within what the governor's 50 ms samples can miss).
        let mut ctx = QueryContext::new(scene());
        for k in 10..=100 {
            let s = (k as f64 * 0.005 / m).min(1.0);
            let x: Vec<f64> = q.iter().zip(&to).map(|(a, b)| a + s * (b - a)).collect();
            let c = ctx.clearance_with(&[&q1, &x], PairMask::ARM_ARM).distance_m - tr.growth(now, now);
            prop_assert!(c > -over - 0.005, "at {} s: {c} (stood at -{over})", k as f64 * 0.005);
        }
    }
}

#[test]
fn inside_a_grown_arm_1_the_way_out_is_allowed_and_the_way_in_is_not() {
    // The arms turned toward each other (clearance 9.4 cm), arm_1 standing and grown by
    // 1 cm more than that. Up the clearance's slope is out; down it is in.
    let q1 = [-0.3, 0.2, 0.2, 0.0, 0.3, 0.0];
    let q = [-0.3, 0.2, 0.2, 0.0, 0.3, 0.0];
    let tr = grown_over(&q1, &q, 0.01).expect("apart");
    let mut ctx = QueryContext::new(scene());
    let mut clear = |x: &[f64]| ctx.clearance_with(&[&q1, x], PairMask::ARM_ARM).distance_m;
    let grad: Vec<f64> = (0..6)
        .map(|j| {
            let (mut up, mut down) = (q.to_vec(), q.to_vec());
            up[j] += 0.01;
            down[j] -= 0.01;
            (clear(&up) - clear(&down)) / 0.02
        })
        .collect();
    let g_max = grad.iter().fold(0.0f64, |a, g| a.max(g.abs()));
    assert!(g_max > 1e-3, "a slope: {grad:?}");
    let out: Vec<f64> = q
        .iter()
        .zip(&grad)
        .map(|(a, g)| a + 0.3 * g / g_max)
        .collect();
    let inward: Vec<f64> = q
        .iter()
        .zip(&grad)
        .map(|(a, g)| a - 0.3 * g / g_max)
        .collect();
    let mut probe = Probe::new(scene(), solo(), ADAPTIVE);
    let now = 0.1;
    let g_out = govern_track(&mut probe, &tr, now, &q, &out, &INSIDE_LIMITS);
    let g_in = govern_track(&mut probe, &tr, now, &q, &inward, &INSIDE_LIMITS);
    assert!(g_out.clearance < 0.0);
    assert!(g_out.scale > 0.0, "out: {g_out:?}");
    assert_eq!(g_in.scale, 0.0, "in: {g_in:?}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// The graph's own scan of the nearest nodes answers as the roadmap's does: the same
    /// nodes, distances and order.
    #[test]
    fn nearest_nodes_from_the_graph_are_the_roadmaps(
        q in proptest::collection::vec(-3.0f64..3.0, 6),
        k in prop_oneof![Just(1usize), Just(12), Just(24), Just(1024), Just(100_000)],
    ) {
        let map = roadmap();
        let graph = Graph::new(map);
        let (got, want) = (graph.nearest_to(map, &q, k), Graph::nearest(map, &q, k));
        prop_assert_eq!(got.len(), want.len());
        for (a, b) in got.iter().zip(&want) {
            prop_assert_eq!((a.0.to_bits(), a.1), (b.0.to_bits(), b.1));
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// A check within a limit of work answers as an unlimited one unless the limit cut it
    /// short; cut, it answers "not free" and says so; and it stops within one query of the
    /// limit (a cycle's planning is bounded whatever it meets).
    #[test]
    fn a_check_within_a_limit_answers_as_an_unlimited_one_or_says_it_was_cut(
        q1 in joints(-0.8, 0.8),
        v in joints(-1.0, 1.0),
        a in joints(-0.9, 0.9),
        b in joints(-0.9, 0.9),
        p in prop::collection::vec((0.1..0.6f64, -0.3..0.3f64, 0.0..0.4f64, 0.0..0.05f64, 0.0..0.4f64), 1..6),
        margin in 0.0..0.06f64,
        share in 0.0..1.2f64,
        points in any::<bool>(),
    ) {
        let belief = if points {
            Belief::Points {
                points: sensed(&p, 0.0, 0.3),
            }
        } else {
            Belief::Arm { track: track(&q1, &v), now: 0.1 }
        };
        let (t0, t1) = (0.15, 0.15 + max_joint_change(&a, &b));
        let mut free = Probe::new(scene(), solo(), ADAPTIVE);
        let want = free.timed_free(&belief, &a, &b, t0, t1, margin);
        // A limit from none to more than the check takes.
        let limit = (share * free.work as f64) as usize;
        let before = free.work;
        let want_static = free.static_free_within(&a, &b, 400);
        let static_limit = (share * (free.work - before) as f64) as usize;
        let mut cut = Probe::new(scene(), solo(), ADAPTIVE);
        cut.limit = limit;
        let got = cut.timed_free(&belief, &a, &b, t0, t1, margin);
        // One query past the limit at most (a query is one unit on this scene of cuboids).
        prop_assert!(cut.work <= limit + 1, "{} > {limit} + 1", cut.work);
        if cut.cut {
            prop_assert!(!got);
            prop_assert_eq!(cut.cuts, 1);
        } else {
            prop_assert_eq!(got, want);
        }
        let mut cut = Probe::new(scene(), solo(), ADAPTIVE);
        cut.limit = static_limit;
        let got = cut.static_free_within(&a, &b, 400);
        prop_assert!(cut.work <= static_limit);
        if cut.cut {
            prop_assert_eq!(got, None);
        } else {
            prop_assert_eq!(got, want_static);
        }
    }
}
