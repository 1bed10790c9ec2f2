//! Scratch: certify a few scenarios and play them back.
use sera_bench::omniscient::*;
use sera_sim::*;
fn main() {
    let scene = sera_scene::Scene::builtin("dual_manipulator_h").unwrap();
    let mut s = OmniscientSettings::default();
    if let Ok(w) = std::env::var("W") {
        s.heuristic_weight = w.parse().unwrap();
    }
    if let Ok(w) = std::env::var("N") {
        s.samples = w.parse().unwrap();
    }
    let t = std::time::Instant::now();
    let map = SpaceTimeMap::build(&scene, &s).unwrap();
    println!(
        "map {} nodes {} edges in {:.1} s",
        map.nodes.len(),
        map.edges(),
        t.elapsed().as_secs_f64()
    );
    let sites = sera_sensors::face_centre_sites(&scene, 1);
    let model = sera_sensors::UltrasonicModel::default();
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let (from, n) = (
        args.first().copied().unwrap_or(1000),
        args.get(1).copied().unwrap_or(10),
    );
    for mode in [Mode::A, Mode::B] {
        for b in [Behaviour::Scripted, Behaviour::Random] {
            let mut cert = 0;
            let mut ok = 0;
            let mut tsum = 0.0;
            let mut csum = 0.0;
            for seed in from..from + n {
                let sc = generate(&scene, seed, mode, b);
                let c = certify(&scene, &map, &sc, &s);
                csum += c.compute_s;
                if c.certified == Some(true) {
                    cert += 1;
                    let mut ctl = OmniscientController::new(&c);
                    let r = run_episode(&scene, &sc, &sites, &model, &mut ctl, 10);
                    if r.outcome == Outcome::Success {
                        ok += 1;
                        tsum += r.execution_s;
                    } else {
                        println!("  seed {seed} {mode:?} {b:?}: certified, T*={:?} but {:?} at {:.2} ({:?})", c.t_star_s, r.outcome, r.execution_s, r.contact);
                    }
                    if (r.execution_s - c.t_star_s.unwrap()).abs() > 1e-9
                        && r.outcome == Outcome::Success
                    {
                        println!(
                            "  seed {seed}: T* {:?} vs executed {}",
                            c.t_star_s, r.execution_s
                        );
                    }
                } else {
                    println!(
                        "  seed {seed} {mode:?} {b:?}: not certified: {:?} ({} exp, {:.2} s)",
                        c.why, c.expansions, c.compute_s
                    );
                }
            }
            println!("{mode:?} {b:?}: certified {cert}/{n}, played ok {ok}, mean T* {:.2} s, compute {:.2} s/episode", tsum / ok.max(1) as f64, csum / n as f64);
        }
    }
}
