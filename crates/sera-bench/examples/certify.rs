//! Certify seeded scenarios with the omniscient bound and play each certificate back in
//! the simulator: `cargo run --release -p sera-bench --example certify -- [FIRST_SEED] [N]`.
//!
//! Prints, per mode and arm_1 behaviour, how many scenarios are certified, whether every
//! certified plan succeeds when the simulator plays it, the mean T* and the planning time.

use sera_bench::omniscient::{certify, OmniscientController, OmniscientSettings, SpaceTimeMap};
use sera_scene::Scene;
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::{generate, run_episode, Behaviour, Mode, Outcome};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let (first, n) = (
        args.first().copied().unwrap_or(1000),
        args.get(1).copied().unwrap_or(5),
    );
    let scene = Scene::builtin("dual_manipulator_h")?;
    let settings = OmniscientSettings::default();
    let t = std::time::Instant::now();
    let map = SpaceTimeMap::build(&scene, &settings)?;
    println!(
        "omniscient roadmap: {} nodes, {} edges in {:.1} s",
        map.nodes.len(),
        map.edges(),
        t.elapsed().as_secs_f64()
    );
    let sites = face_centre_sites(&scene, sera_scene::ADAPTIVE);
    let model: sera_sensors::Sensor = std::sync::Arc::new(UltrasonicModel::default());
    for mode in [Mode::A, Mode::B] {
        for b in [Behaviour::Scripted, Behaviour::Random] {
            let (mut certified, mut played, mut t_star, mut compute) = (0, 0, 0.0, 0.0);
            for seed in first..first + n {
                let sc = generate(&scene, seed, mode, b);
                let c = certify(&scene, &map, &sc, &settings);
                compute += c.compute_s;
                match (c.certified, c.t_star_s) {
                    (Some(true), Some(ts)) => {
                        certified += 1;
                        t_star += ts;
                        let mut ctl = OmniscientController::new(&c);
                        let r = run_episode(&scene, &sc, &sites, &model, &mut ctl, 10);
                        played += usize::from(r.outcome == Outcome::Success);
                    }
                    _ => println!("  seed {seed} {mode:?} {b:?}: not certified ({:?})", c.why),
                }
            }
            println!(
                "{mode:?} {b:?}: {certified}/{n} certified, {played} played back successfully, mean T* {:.2} s, planning {:.3} s per scenario",
                t_star / f64::from(certified.max(1)),
                compute / n as f64
            );
        }
    }
    Ok(())
}
