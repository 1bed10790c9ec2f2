//! The runner and the table: the same experiment run whole or in shards gives the same
//! records in the same order (all but the wall-clock compute times, which are measured),
//! and the merge refuses shards that do not make up one experiment.

use sera_bench::table::Machine;
use sera_bench::{run, Episode, Experiment, Inputs, Method, OmniscientSettings, Shard, Table1};
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{Behaviour, Mode, SeraSettings};

fn experiment(shard: Shard) -> Experiment {
    Experiment {
        methods: vec![Method::Omniscient, Method::Drrt],
        modes: vec![Mode::A],
        behaviours: vec![
            Behaviour::Scripted,
            Behaviour::Random,
            Behaviour::Adversarial,
        ],
        first_seed: 1000,
        trials: 3,
        time_limit_s: 12.0,
        certify: true,
        omniscient: OmniscientSettings::default(),
        log_every: 10,
        faults: sera_sim::SensorFaults::None,
        shard,
    }
}

/// The record without what the wall clock measured.
fn deterministic(e: &Episode) -> String {
    let mut e = e.clone();
    e.compute_s = 0.0;
    e.t_total_s = 0.0;
    e.replan_us.clear();
    // Wall-clock cycle times vary; how many cycles ran does not.
    e.cycles = sera_sim::CycleTimes {
        cycles: e.cycles.cycles,
        ..Default::default()
    };
    serde_json::to_string(&e).unwrap()
}

#[test]
fn shards_merge_into_the_records_of_one_run() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let sites = face_centre_sites(&scene, 1);
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    let settings = SeraSettings::default();
    let inputs = Inputs {
        scene: &scene,
        sites: &sites,
        model: &model,
        settings: &settings,
        roadmap: None,
        sera_roadmap: None,
        joint_roadmap: None,
        mpnet: None,
        perception: sera_sim::PerceptionKind::Sensors,
    };
    let quiet = |_: &str, _: u64, _: u64| {};
    let none = |_: &_, _: &_, _: &_| Ok(());
    let whole = run(&inputs, &experiment(Shard::ALL), &quiet, &none).unwrap();
    // The omniscient bound skips adversarial episodes.
    assert_eq!(whole.len(), 2 * 3 + 3 * 3);
    assert_eq!(experiment(Shard::ALL).episodes(), whole.len());
    for e in &whole {
        assert_eq!(e.time_limit_s, 12.0);
        match e.behaviour {
            Behaviour::Adversarial => {
                assert_eq!(e.certified, None);
                assert!(e.adversary.is_some());
            }
            _ => assert!(e.certified.is_some()),
        }
        assert_eq!(e.fault.is_some(), e.outcome == sera_sim::Outcome::Collision);
    }
    let parts: Vec<(std::path::PathBuf, Table1)> = (0..2)
        .map(|i| {
            let exp = experiment(Shard { index: i, count: 2 });
            let eps = run(&inputs, &exp, &quiet, &none).unwrap();
            (
                format!("shard{i}").into(),
                Table1::new(exp, eps, serde_json::json!({}), Machine::here(1), 1.0),
            )
        })
        .collect();
    // A shard given twice, or one missing, is refused.
    let twice = vec![parts[0].clone(), parts[0].clone()];
    assert!(Table1::merge(twice).is_err());
    assert!(Table1::merge(vec![parts[1].clone()]).is_err());
    let merged = Table1::merge(parts.clone()).unwrap();
    assert_eq!(merged.episodes.len(), whole.len());
    for (a, b) in merged.episodes.iter().zip(&whole) {
        assert_eq!(deterministic(a), deterministic(b));
    }
    // The merge keeps every shard's record as it was, byte for byte.
    for (_, p) in &parts {
        for e in &p.episodes {
            let m = merged
                .episodes
                .iter()
                .find(|m| {
                    (m.method, m.mode, m.behaviour, m.seed)
                        == (e.method, e.mode, e.behaviour, e.seed)
                })
                .unwrap();
            assert_eq!(
                serde_json::to_string(m).unwrap(),
                serde_json::to_string(e).unwrap()
            );
        }
    }
    // The merged table is the single run's table (cells from the same records).
    let single = Table1::new(
        experiment(Shard::ALL),
        whole,
        serde_json::json!({}),
        Machine::here(1),
        1.0,
    );
    assert_eq!(single.certified, merged.certified);
    // A shard of another experiment is refused.
    let mut other = parts.clone();
    other[1].1.experiment.time_limit_s = 20.0;
    assert!(Table1::merge(other).is_err());
}

#[test]
fn a_shard_is_parsed_or_refused_with_its_text() {
    assert_eq!(Shard::parse("1/4").unwrap(), Shard { index: 1, count: 4 });
    for bad in ["4/4", "1", "a/b", "0/0", "-1/3"] {
        let e = Shard::parse(bad).unwrap_err().to_string();
        assert!(e.contains(bad), "{e}");
    }
}
