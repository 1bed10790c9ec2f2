//! sera's space-time controller on hand-made scenarios, told arm_1's joints (the oracle,
//! and the joint-states perception with its delay), on the shipped 6-D roadmap:
//! - arm_1 parked across arm_2's straight leg: arm_2 goes round or waits, never touches,
//!   never times out;
//! - arm_1 sweeping through the leg and leaving: arm_2 waits and then goes, within 1.3 ×
//!   the omniscient bound's T\*;
//! - arm_1 moving away from arm_2 (which starts beside it): no slowdown, arm_2 takes its
//!   straight leg at full speed;
//! - the same seed gives the same trace, state machine and paths — with the estimate of
//!   arm_1 updated on its own thread too;
//! - on the sensors with the estimate, a hold beside a parked arm_1 shrinks the estimate's
//!   pad, and arm_2 reaches targets it did not without.

use std::path::PathBuf;
use std::sync::OnceLock;

use sera_bench::omniscient::{certify, OmniscientSettings, SpaceTimeMap};
use sera_graph::roadmap::max_joint_change;
use sera_graph::Roadmap;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings, ADAPTIVE};
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{
    generate, run_episode, Behaviour, ControlState, EpisodeResult, Fault, Mode, Outcome,
    PerceptionKind, Scenario, SeraController, SeraSettings,
};

fn scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| Scene::builtin("dual_manipulator_h").unwrap())
}

fn roadmap() -> &'static Roadmap {
    static R: OnceLock<Roadmap> = OnceLock::new();
    R.get_or_init(|| {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/demo/graph-6d/roadmap.safetensors");
        Roadmap::load(&p).unwrap()
    })
}

fn map() -> &'static SpaceTimeMap {
    static M: OnceLock<SpaceTimeMap> = OnceLock::new();
    M.get_or_init(|| SpaceTimeMap::build(scene(), &OmniscientSettings::default()).unwrap())
}

fn run(sc: &Scenario, kind: PerceptionKind) -> EpisodeResult {
    run_with(sc, kind, SeraSettings::default())
}

fn run_with(sc: &Scenario, kind: PerceptionKind, settings: SeraSettings) -> EpisodeResult {
    let scene = scene();
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let sites = face_centre_sites(scene, ADAPTIVE);
    let mut c = SeraController::new(scene, roadmap(), sites.clone(), model.clone(), settings)
        .unwrap()
        .with_perception(kind);
    run_episode(scene, sc, &sites, &model, &mut c, 1)
}

/// Does arm_2's straight leg from its start to its first target touch arm_1 standing at
/// `q1`?
fn leg_blocked(sc: &Scenario, q1: &[f64]) -> bool {
    let mut ctx = QueryContext::new(scene());
    let goal = &sc.arm2_targets[0].1;
    !ctx.swept_check(
        &[q1, &sc.q2_start],
        &[q1, goal],
        PairMask::ARM_ARM,
        &SweptSettings::default(),
    )
    .is_free()
}

/// Scripted mode-A scenarios whose park blocks arm_2's straight leg (the generator only
/// accepts such parks).
fn parks(n: usize) -> Vec<Scenario> {
    (0..)
        .map(|seed| generate(scene(), seed, Mode::A, Behaviour::Scripted))
        .filter(|sc| !sc.arm2_targets.is_empty() && leg_blocked(sc, &sc.arm1_targets[0]))
        .take(n)
        .collect()
}

const KINDS: [PerceptionKind; 2] = [PerceptionKind::Oracle, PerceptionKind::JOINT_STATES];

#[test]
fn parked_across_the_leg_arm_2_goes_round_or_waits_and_never_touches() {
    for base in parks(6) {
        // arm_1 parked there from the start, for good.
        let sc = Scenario {
            behaviour: Behaviour::Still,
            q1_start: base.arm1_targets[0].clone(),
            ..base.clone()
        };
        for kind in KINDS {
            let r = run(&sc, kind);
            assert_eq!(
                r.outcome,
                Outcome::Success,
                "seed {} {kind:?}: {:?} after {} s ({:?})",
                sc.seed,
                r.outcome,
                r.execution_s,
                r.contact
            );
            assert!(r.min_clearance_m > 0.0);
            // It did not go straight: the straight leg is blocked.
            let straight = max_joint_change(&sc.q2_start, &sc.arm2_targets[0].1);
            assert!(
                r.execution_s > straight,
                "seed {}: {} s, straight {straight} s",
                sc.seed,
                r.execution_s
            );
        }
    }
}

#[test]
fn arm_1_sweeping_through_and_leaving_arm_2_waits_then_goes_within_1_3_t_star() {
    let map = map();
    let mut tried = 0;
    for base in parks(8) {
        // arm_1 sweeps into the leg, to its park, and out again to where it started.
        let sc = Scenario {
            behaviour: Behaviour::Random,
            arm1_random: vec![base.arm1_targets[0].clone(), base.q1_start.clone()],
            ..base.clone()
        };
        let c = certify(scene(), map, &sc, &OmniscientSettings::default());
        let Some(t_star) = c.t_star_s.filter(|_| c.certified == Some(true)) else {
            continue;
        };
        tried += 1;
        for kind in KINDS {
            let r = run(&sc, kind);
            assert_eq!(
                r.outcome,
                Outcome::Success,
                "seed {} {kind:?}: {:?} ({:?})",
                sc.seed,
                r.outcome,
                r.contact
            );
            assert!(
                r.execution_s <= 1.3 * t_star,
                "seed {} {kind:?}: {} s against T* {t_star} s",
                sc.seed,
                r.execution_s
            );
        }
    }
    assert!(tried >= 4, "only {tried} certified");
}

/// The smallest clearance of arm_2's straight leg `a → b` from arm_1 standing at `q1`
/// (sampled every 0.02 rad).
fn leg_clearance(a: &[f64], b: &[f64], q1: &[f64]) -> f64 {
    let mut ctx = QueryContext::new(scene());
    let n = (max_joint_change(a, b) / 0.02).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| {
            let s = k as f64 / n as f64;
            let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + s * (y - x)).collect();
            ctx.clearance_with(&[q1, &q], PairMask::ARM_ARM).distance_m
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn arm_1_moving_away_does_not_slow_arm_2() {
    let scene = scene();
    let parked: Vec<Vec<f64>> = parks(30)
        .iter()
        .map(|s| s.arm1_targets[0].clone())
        .collect();
    let mut tried = 0;
    for base in parks(30) {
        let goal = base.arm2_targets[0].1.clone();
        let d2 = max_joint_change(&base.q2_start, &goal);
        // arm_1 starts beside arm_2's leg (another scenario's park, 5–20 cm from it) and
        // leaves at once, turning away; only where arm_2's straight leg at full speed keeps
        // 5 cm from arm_1 leaving at its own (the two motions timed together).
        let Some(q1) = parked.iter().find(|q1| {
            let c = leg_clearance(&base.q2_start, &goal, q1);
            if !(0.05..0.2).contains(&c) {
                return false;
            }
            let mut away = (*q1).clone();
            away[0] = -1.5;
            let d1 = max_joint_change(q1, &away);
            let q1_end: Vec<f64> = q1
                .iter()
                .zip(&away)
                .map(|(a, b)| a + (d2 / d1).min(1.0) * (b - a))
                .collect();
            QueryContext::new(scene)
                .swept_check(
                    &[q1, &base.q2_start],
                    &[&q1_end, &goal],
                    PairMask::ARM_ARM,
                    &SweptSettings {
                        margin_m: 0.05,
                        ..SweptSettings::default()
                    },
                )
                .is_free()
        }) else {
            continue;
        };
        let mut away = q1.clone();
        away[0] = -1.5;
        let sc = Scenario {
            behaviour: Behaviour::Random,
            arm1_random: vec![away],
            q1_start: q1.clone(),
            ..base.clone()
        };
        tried += 1;
        for kind in KINDS {
            let r = run(&sc, kind);
            assert_eq!(r.outcome, Outcome::Success, "seed {} {kind:?}", sc.seed);
            // The straight leg at full speed, after the few cycles a new target's
            // preparation takes.
            assert!(
                r.execution_s <= d2 + 0.1,
                "seed {} {kind:?}: {} s, the straight leg {d2} s",
                sc.seed,
                r.execution_s
            );
            assert!(
                r.trace.iter().all(|row| row.telemetry.speed_scale == 1.0),
                "seed {} {kind:?}: slowed",
                sc.seed
            );
            assert!(!r.states.iter().any(|(_, s)| *s == ControlState::Stopped));
        }
    }
    assert!(
        tried >= 3,
        "only {tried} scenarios with arm_1 beside the leg"
    );
}

#[test]
fn the_same_seed_gives_the_same_trace_and_states() {
    for (seed, mode, b) in [
        (3, Mode::B, Behaviour::Scripted),
        (4, Mode::A, Behaviour::Random),
    ] {
        let sc = generate(scene(), seed, mode, b);
        for kind in [PerceptionKind::Sensors, PerceptionKind::JOINT_STATES] {
            let (a, b) = (run(&sc, kind), run(&sc, kind));
            assert_eq!(a.trace, b.trace, "seed {seed} {kind:?}");
            assert_eq!(a.states, b.states);
            assert_eq!(a.paths, b.paths);
            assert_eq!(a.outcome, b.outcome);
            // The state machine was logged, starting in its planning state.
            assert_eq!(a.states.first().map(|s| s.1), Some(ControlState::Planning));
        }
    }
}

/// The estimate of arm_1 runs on a thread of its own and the cycle takes its result a frame
/// late, waiting for it if need be: how the threads were scheduled does not reach the
/// episode.
#[test]
fn with_the_estimate_on_its_own_thread_the_same_seed_gives_the_same_episode() {
    let mut settings = SeraSettings::default();
    settings.features.estimate = true;
    let sc = generate(scene(), 5, Mode::B, Behaviour::Scripted);
    let a = run_with(&sc, PerceptionKind::Sensors, settings.clone());
    let b = run_with(&sc, PerceptionKind::Sensors, settings);
    assert!(a.stats.estimate_updates > 0, "the estimate took readings");
    assert_eq!(a.trace, b.trace);
    assert_eq!(a.states, b.states);
    assert_eq!(a.paths, b.paths);
    // Every counter but the wall-clock times.
    let counted = |r: &EpisodeResult| {
        let mut s = r.stats.clone();
        (s.plan_ns, s.replan_ns, s.estimate_ns) = (0, Vec::new(), Vec::new());
        s
    };
    assert_eq!(counted(&a), counted(&b));
    assert_eq!(a.stats.estimate_ns.len(), a.stats.estimate_updates);
    assert_eq!(a.outcome, b.outcome);
}

#[test]
fn a_hold_beside_a_parked_arm_1_shrinks_the_estimates_pad_and_arm_2_gets_through() {
    // Tuning seed 1, mode B, scripted: without the yield arm_2 reaches two of its three
    // targets and times out on the third, beside the parked arm_1; with it, all three.
    // The yield alone: without the estimate's guard. (Until stop 45 this was seed 3; with
    // backing off from a parked arm_1, which works since, that episode has no hold.)
    let sc = generate(scene(), 1, Mode::B, Behaviour::Scripted);
    let mut settings = SeraSettings::default();
    settings.features.estimate = true;
    settings.spacetime.estimate_guard = false;
    let with = run_with(&sc, PerceptionKind::Sensors, settings.clone());
    settings.spacetime.estimate_yield_s = 0.0;
    let without = run_with(&sc, PerceptionKind::Sensors, settings);
    assert!(with.stats.estimate_used > 0, "the estimate stood for arm_1");
    assert!(with.stats.estimate_yields > 0, "a hold shrank the pad");
    assert_eq!(without.stats.estimate_yields, 0);
    assert_eq!(with.outcome, Outcome::Success, "{:?}", with.contact);
    assert!(
        with.targets_reached > without.targets_reached,
        "with the yield {} targets, without {}",
        with.targets_reached,
        without.targets_reached
    );
}

#[test]
fn a_parked_wrist_no_sensor_hears_is_guarded_by_the_estimates_mean() {
    // Tuning seed 106, mode A, scripted: arm_1 parks with its wrist across arm_2's way, and
    // for the last half second before arm_2 gets there no cone hears it. The echo points
    // are gone; the estimate, its particles spread out unheard, does not stand for arm_1,
    // but its mean still has the wrist within centimetres.
    let sc = generate(scene(), 106, Mode::A, Behaviour::Scripted);
    let mut settings = SeraSettings::default();
    settings.features.estimate = true;
    let with = run_with(&sc, PerceptionKind::Sensors, settings.clone());
    settings.spacetime.estimate_guard = false;
    let without = run_with(&sc, PerceptionKind::Sensors, settings);
    assert!(with.stats.estimate_guarded > 0, "the mean guarded arm_2");
    assert_eq!(without.stats.estimate_guarded, 0);
    assert_eq!(with.outcome, Outcome::Success, "{:?}", with.contact);
    // Without the guard arm_2 drives into the wrist.
    let contact = without.contact.as_ref().map(|c| c.fault);
    assert_eq!(contact, Some(Fault::Arm2Moving), "{:?}", without.outcome);
}

#[test]
fn after_a_hold_the_guard_keeps_governing_without_its_pad() {
    // Tuning seed 61, mode B, scripted: with the guard set aside after a hold, arm_2 drives
    // its link6 into arm_1's parked link6 at 6.7 s. The guard's mean without its pad still
    // stops it, and arm_2 reaches its three targets. (Until stop 45 this was seed 55 mode A;
    // backing off from a parked arm_1, which works since, changed that episode.) The guard
    // as a brake alone, the governor's: with the plans keeping clear of it too (the default
    // since stop 45) arm_2 takes another way here and gets through either way.
    let sc = generate(scene(), 61, Mode::B, Behaviour::Scripted);
    let mut settings = SeraSettings::default();
    settings.features.estimate = true;
    assert!(settings.spacetime.estimate_guard_plans, "the default");
    settings.spacetime.estimate_guard_plans = false;
    assert!(settings.spacetime.estimate_guard_thin, "the default");
    let thin = run_with(&sc, PerceptionKind::Sensors, settings.clone());
    settings.spacetime.estimate_guard_thin = false;
    let aside = run_with(&sc, PerceptionKind::Sensors, settings);
    assert!(thin.stats.estimate_yields > 0 && aside.stats.estimate_yields > 0);
    assert_eq!(thin.outcome, Outcome::Success, "{:?}", thin.contact);
    let contact = aside.contact.as_ref().map(|c| c.fault);
    assert_eq!(contact, Some(Fault::Arm2Moving), "{:?}", aside.outcome);
}

#[test]
fn beside_a_parked_arm_1_a_hold_is_broken_by_backing_off() {
    // Tuning seed 158, mode A, scripted: arm_1 parks 3 cm from arm_2 at t ≈ 2.4 s and the
    // estimated arm, grown by its spread, covers where arm_2 stands; every search comes back
    // empty. A way out counted from where the arm stands can never keep more room than
    // standing there (the start is every way's first sample), so the hold was never broken
    // and the episode timed out after 17 holds. Counted from the first step away, it backs
    // off and reaches the target.
    let sc = generate(scene(), 158, Mode::A, Behaviour::Scripted);
    let mut settings = SeraSettings::default();
    settings.features.estimate = true;
    let r = run_with(&sc, PerceptionKind::Sensors, settings);
    assert_eq!(r.outcome, Outcome::Success, "{:?}", r.contact);
    assert!(r.stats.evasions > 0, "backed off: {:?}", r.stats);
}
