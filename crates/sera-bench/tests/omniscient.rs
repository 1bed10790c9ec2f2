//! The omniscient bound, tested against the simulator it claims to predict:
//! - every certified episode (seeded scripted and random scenarios of both modes), played
//!   back in the simulator, succeeds, and the simulator registers the last target exactly
//!   at T\*;
//! - the plan keeps the speed and acceleration limits and the 1 cm margin from arm_1's
//!   true geometry at every step of the simulator's own trace;
//! - a time limit too short for any motion is not certified; adversarial episodes are never
//!   certified.

use std::sync::OnceLock;

use rayon::prelude::*;
use sera_bench::omniscient::{certify, OmniscientController, OmniscientSettings, SpaceTimeMap};
use sera_scene::{PairMask, QueryContext, Scene};
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{generate, run_episode, Behaviour, Mode, Outcome};

fn scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| Scene::builtin("dual_manipulator_h").unwrap())
}

fn map() -> &'static SpaceTimeMap {
    static M: OnceLock<SpaceTimeMap> = OnceLock::new();
    M.get_or_init(|| SpaceTimeMap::build(scene(), &OmniscientSettings::default()).unwrap())
}

#[test]
fn every_certified_episode_succeeds_in_the_simulator_at_t_star() {
    let scene = scene();
    let s = OmniscientSettings::default();
    let sites = face_centre_sites(scene, 1);
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let mut cases = Vec::new();
    for mode in [Mode::A, Mode::B] {
        for b in [Behaviour::Scripted, Behaviour::Random, Behaviour::Still] {
            for seed in 0..12u64 {
                cases.push((mode, b, seed));
            }
        }
    }
    // Built here, not inside the parallel loop: a rayon worker blocked on the OnceLock
    // while another builds the map with rayon would deadlock.
    let map = map();
    let results: Vec<(Mode, Behaviour, u64, bool)> = cases
        .par_iter()
        .map(|&(mode, b, seed)| {
            let sc = generate(scene, seed, mode, b);
            let c = certify(scene, map, &sc, &s);
            let Some(true) = c.certified else {
                return (mode, b, seed, false);
            };
            let t_star = c.t_star_s.unwrap();
            let mut ctl = OmniscientController::new(&c);
            let r = run_episode(scene, &sc, &sites, &model, &mut ctl, 1);
            assert_eq!(
                r.outcome,
                Outcome::Success,
                "seed {seed} {mode:?} {b:?}: certified (T* {t_star}) but {:?} at {} s: {:?}",
                r.outcome,
                r.execution_s,
                r.contact
            );
            assert!(
                (r.execution_s - t_star).abs() < 1e-6,
                "seed {seed} {mode:?} {b:?}: registered at {} s, T* {t_star} s",
                r.execution_s
            );
            // The margin holds at every step of the simulator's trace (its own clearance).
            assert!(
                r.min_clearance_m >= s.margin_m,
                "seed {seed} {mode:?} {b:?}: {} m",
                r.min_clearance_m
            );
            // Speed and acceleration limits, from the trace's joint values (every step).
            let dt = sc.dt;
            let q: Vec<&Vec<f64>> = std::iter::once(&sc.q2_start)
                .chain(r.trace.iter().map(|row| &row.q2))
                .collect();
            for w in q.windows(3) {
                for ((a, b), c) in w[0].iter().zip(w[1].iter()).zip(w[2].iter()) {
                    let v1 = (b - a) / dt;
                    let v2 = (c - b) / dt;
                    assert!(v2.abs() <= s.speed_rad_s + 1e-9, "speed {v2}");
                    // A sampled trapezoid's step-to-step change stays within a·dt (+ the
                    // rounding of sampling a corner).
                    assert!(
                        ((v2 - v1) / dt).abs() <= s.accel_rad_s2 * 1.5 + 1e-6,
                        "accel {}",
                        (v2 - v1) / dt
                    );
                }
            }
            (mode, b, seed, true)
        })
        .collect();
    let certified = results.iter().filter(|r| r.3).count();
    eprintln!("{certified} of {} certified and played back", results.len());
    // These scenarios are solvable by construction (SPEC.md's rest clearance): nearly all
    // must be certified, or the bound is too weak to be a reference.
    assert!(
        certified * 10 >= results.len() * 9,
        "{certified} of {}: {results:?}",
        results.len()
    );
}

#[test]
fn no_certificate_without_time_or_against_an_adversary() {
    let scene = scene();
    let s = OmniscientSettings::default();
    let mut sc = generate(scene, 3, Mode::A, Behaviour::Scripted);
    sc.time_limit_per_target_s = 0.2;
    let c = certify(scene, map(), &sc, &s);
    assert_eq!(c.certified, Some(false), "{:?}", c.why);
    assert!(c.t_star_s.is_none() && c.why.is_some());
    let sc = generate(scene, 3, Mode::A, Behaviour::Adversarial);
    let c = certify(scene, map(), &sc, &s);
    assert_eq!(c.certified, None);
    assert!(c.t_star_s.is_none());
}

#[test]
fn the_certified_trajectory_keeps_the_margin_between_the_simulators_steps_too() {
    // An independent check of the planner's conservative advancement: the plan is sampled
    // ten times per simulator step against arm_1's motion, both linear between steps.
    let scene = scene();
    let s = OmniscientSettings::default();
    let sites = face_centre_sites(scene, 1);
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let mut ctx = QueryContext::new(scene);
    for seed in 0..4u64 {
        let sc = generate(scene, seed, Mode::B, Behaviour::Scripted);
        let c = certify(scene, map(), &sc, &s);
        if c.certified != Some(true) {
            continue;
        }
        let mut ctl = OmniscientController::new(&c);
        let r = run_episode(scene, &sc, &sites, &model, &mut ctl, 1);
        let mut least = f64::INFINITY;
        let rows: Vec<(&Vec<f64>, &Vec<f64>)> = std::iter::once((&sc.q1_start, &sc.q2_start))
            .chain(r.trace.iter().map(|row| (&row.q1, &row.q2)))
            .collect();
        for w in rows.windows(2) {
            for k in 0..10 {
                let f = k as f64 / 10.0;
                let lerp = |a: &[f64], b: &[f64]| -> Vec<f64> {
                    a.iter().zip(b).map(|(x, y)| x + f * (y - x)).collect()
                };
                let (q1, q2) = (lerp(w[0].0, w[1].0), lerp(w[0].1, w[1].1));
                least = least.min(
                    ctx.clearance_with(&[&q1, &q2], PairMask::ARM_ARM)
                        .distance_m,
                );
            }
        }
        assert!(least >= s.margin_m - 1e-9, "seed {seed}: {least} m");
    }
}
