//! Planning and trajectories on a hand-made roadmap with known answers, save/load, and a
//! roadmap built end to end from a small trained VAE.

use proptest::prelude::*;
use sera_graph::plan::PlanStatus;
use sera_graph::roadmap::{components, Node};
use sera_graph::{BuildSettings, Builder, Planner, Progress, Repair, Roadmap, Trajectory};
use sera_scene::{PairMask, QueryContext, Scene};

/// A 9 × 5 grid over arm_2's joint1 × joint2 (other joints 0), 4-neighbour edges.
fn grid() -> Roadmap {
    let (nx, ny) = (9usize, 5usize);
    let mut nodes = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            let q = vec![
                -1.2 + 0.3 * ix as f64,
                -0.4 + 0.2 * iy as f64,
                0.0,
                0.0,
                0.0,
                0.0,
            ];
            nodes.push(Node {
                latent: [ix as f64, iy as f64],
                q,
                q_other: vec![0.0; 6],
                safe_prob: 1.0,
            });
        }
    }
    let mut edges = Vec::new();
    let id = |x: usize, y: usize| (y * nx + x) as u32;
    for y in 0..ny {
        for x in 0..nx {
            if x + 1 < nx {
                edges.push((id(x, y), id(x + 1, y), 0.3));
            }
            if y + 1 < ny {
                edges.push((id(x, y), id(x, y + 1), 0.2));
            }
        }
    }
    Roadmap {
        arm: 1,
        nodes,
        edges,
    }
}

#[test]
fn the_shortest_path_and_blocking_behave_as_on_paper() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let map = grid();
    let p = Planner::new(&map, &scene).unwrap();
    let n = map.nodes.len();
    // Corner to corner: 8 steps of 0.3 and 4 of 0.2.
    let (cost, path) = p.search(0, (n - 1) as u32, &vec![false; n], true).unwrap();
    assert!((cost - (8.0 * 0.3 + 4.0 * 0.2)).abs() < 1e-12);
    assert_eq!(path.len(), 13);
    // Block the middle column except its top cell: the path must go over the top.
    let mut blocked = vec![false; n];
    for y in 0..4 {
        blocked[y * 9 + 4] = true;
    }
    let (_, path) = p.search(9 * 2, 9 * 2 + 8, &blocked, true).unwrap();
    assert!(path.iter().all(|&i| !blocked[i as usize]));
    assert!(path.contains(&(4 * 9 + 4)));
    // Block the whole column: no path.
    blocked[4 * 9 + 4] = true;
    assert!(p.search(0, 8, &blocked, true).is_none());
    // Planning from configurations attaches them to their nearest nodes.
    let out = p.plan(
        &[-1.2, -0.4, 0.0, 0.0, 0.0, 0.0],
        &[1.2, 0.4, 0.0, 0.0, 0.0, 0.0],
        &vec![false; n],
        true,
    );
    assert_eq!(out.status, PlanStatus::Solved);
    assert_eq!(out.nodes.first(), Some(&0));
    let out = p.plan(&[0.0; 6], &[0.0; 6], &vec![true; n], true);
    assert_eq!(out.status, PlanStatus::InvalidStart);
}

proptest! {
    #[test]
    fn a_star_costs_what_dijkstra_costs(seed in 0u64..1000, from in 0u32..45, to in 0u32..45) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let map = grid();
        let p = Planner::new(&map, &scene).unwrap();
        let blocked: Vec<bool> = (0..45u64).map(|i| (i.wrapping_mul(2654435761) ^ seed) % 4 == 0 && i as u32 != from && i as u32 != to).collect();
        let a = p.search(from, to, &blocked, true);
        let d = p.search(from, to, &blocked, false);
        let reference = p.search_petgraph(from, to, &blocked);
        let field = p.distance_field(to);
        let guided = p.search_guided(from, to, &|i| blocked[i], &|i| field[i]);
        prop_assert_eq!(a.is_some(), d.is_some());
        prop_assert_eq!(a.is_some(), reference.is_some());
        prop_assert_eq!(a.is_some(), guided.is_some());
        // Weighted A* finds a path exactly when one exists, within `weight` of the best.
        let weighted = p.search_weighted(from, to, &|i| blocked[i], &|_| 0.0, &|i| field[i], 2.5, usize::MAX);
        prop_assert_eq!(a.is_some(), weighted.is_some());
        if let (Some((ca, pa)), Some((cd, _)), Some((cr, _)), Some((cg, _))) = (a, d, reference, guided) {
            prop_assert!((ca - cd).abs() < 1e-9);
            prop_assert!((ca - cr).abs() < 1e-9, "ours {} vs petgraph {}", ca, cr);
            prop_assert!((ca - cg).abs() < 1e-9);
            let (cw, pw) = weighted.unwrap();
            prop_assert!(cw >= ca - 1e-9 && cw <= 2.5 * ca + 1e-9, "weighted {} vs best {}", cw, ca);
            prop_assert!(pw.iter().all(|&i| !blocked[i as usize]));
            // Consecutive path nodes are edges.
            for w in pa.windows(2) {
                let (x, y) = (w[0].min(w[1]), w[0].max(w[1]));
                prop_assert!(map.edges.iter().any(|&(a, b, _)| a.min(b) == x && a.max(b) == y));
            }
        }
    }
}

proptest! {
    /// A search spread over bounded runs (any chunking of its expansions) is the search run
    /// at once: the same path and cost, and "no path" exactly when there is none. And the
    /// distance field is the exact (petgraph) distance to its node.
    #[test]
    fn a_search_resumed_in_chunks_is_the_search_at_once(
        seed in 0u64..1000,
        from in 0u32..45,
        to in 0u32..45,
        chunk in 1usize..12,
        weight in 1.0f64..3.0,
    ) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let map = grid();
        let p = Planner::new(&map, &scene).unwrap();
        let blocked: Vec<bool> = (0..45u64).map(|i| (i.wrapping_mul(2654435761) ^ seed) % 4 == 0 && i as u32 != from && i as u32 != to).collect();
        let field = p.distance_field(to);
        let free = vec![false; 45];
        let exact = p.search_petgraph(from, to, &free).map(|(c, _)| c);
        prop_assert_eq!(exact.is_some(), field[from as usize].is_finite());
        if let Some(c) = exact {
            prop_assert!((c - field[from as usize]).abs() < 1e-9, "field {} vs petgraph {}", field[from as usize], c);
        }
        let pen = |i: usize| if i % 5 == 0 { 0.3 } else { 0.0 };
        let at_once = p.search_weighted(from, to, &|i| blocked[i], &pen, &|i| field[i], weight, usize::MAX);
        let mut job = p.start_search(from, to, &|i| blocked[i], &|i| field[i], weight).unwrap();
        let mut runs = 0;
        let resumed = loop {
            runs += 1;
            match p.resume(&mut job, &|i| blocked[i], &pen, &|i| field[i], chunk) {
                Progress::Paused => prop_assert!(job.expansions() == runs * chunk),
                Progress::NoPath => break None,
                Progress::Found(c, path) => break Some((c, path)),
            }
            prop_assert!(runs <= 46, "a search of 45 nodes ends within 45 expansions");
        };
        prop_assert_eq!(at_once, resumed);
        // Other searches of the planner may run between two runs of a job.
        let _ = p.search(from, to, &blocked, true);
    }
}

#[test]
fn trajectories_keep_the_speed_and_acceleration_limits() {
    let wps = vec![
        vec![0.0, 0.0],
        vec![1.0, -0.5],
        vec![1.05, -0.5],
        vec![0.2, 0.7],
    ];
    let t = Trajectory::new(wps.clone(), 1.0, 2.0);
    // Rest-to-rest per segment: 1.0 rad needs 1/2 + 1/1 = 1.5 s; 0.05 rad needs 2√(0.025) s.
    assert!((t.times[1] - 1.5).abs() < 1e-12);
    assert!((t.times[2] - t.times[1] - 2.0 * 0.025f64.sqrt()).abs() < 1e-12);
    for (k, w) in wps.iter().enumerate() {
        let q = t.sample(t.times[k]);
        assert!(q.iter().zip(w).all(|(a, b)| (a - b).abs() < 1e-9));
    }
    let dt = 1e-3;
    let mut prev = t.sample(0.0);
    let mut prev_v = [0.0; 2];
    let mut s = dt;
    while s <= t.duration() + dt {
        let q = t.sample(s);
        for i in 0..2 {
            let v = (q[i] - prev[i]) / dt;
            assert!(v.abs() <= 1.0 + 1e-6, "speed {v} at {s}");
            assert!(
                ((v - prev_v[i]) / dt).abs() <= 2.0 + 1e-3,
                "accel {} at {s}",
                (v - prev_v[i]) / dt
            );
            prev_v[i] = v;
        }
        prev = q;
        s += dt;
    }
}

#[test]
fn roadmaps_round_trip_through_their_file() {
    let map = grid();
    let dir = std::env::temp_dir().join(format!("sera-graph-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("roadmap.safetensors");
    map.save(&f).unwrap();
    assert_eq!(Roadmap::load(&f).unwrap(), map);
    std::fs::write(&f, b"not a roadmap").unwrap();
    assert!(Roadmap::load(&f)
        .unwrap_err()
        .to_string()
        .contains("roadmap.safetensors"));
    // Issue 15: what planning relies on is checked where the file is read.
    let bad = |edit: &dyn Fn(&mut Roadmap), needle: &str| {
        let mut m = grid();
        edit(&mut m);
        m.save(&f).unwrap();
        let e = Roadmap::load(&f).unwrap_err().to_string();
        assert!(
            e.contains("roadmap.safetensors") && e.contains(needle),
            "{e}"
        );
    };
    bad(
        &|m| m.nodes[3].q[2] = f64::NAN,
        "node 3 joint 2 is not finite",
    );
    bad(
        &|m| m.nodes[1].q_other[0] = f64::INFINITY,
        "'q_other': node 1",
    );
    bad(&|m| m.edges[0].2 = -1.0, "edge 0 has length -1");
    bad(&|m| m.nodes[0].safe_prob = 2.0, "not a probability");
    bad(
        &|m| {
            m.nodes.clear();
            m.edges.clear();
        },
        "no node",
    );
    // NaN latents are what decoded and joint-space roadmaps hold: accepted.
    let mut m = grid();
    m.nodes[0].latent = [f64::NAN; 2];
    m.save(&f).unwrap();
    assert!(Roadmap::load(&f).is_ok());
    let (label, count) = components(5, &[(0, 1, 1.0), (3, 4, 1.0), (1, 2, 1.0)]);
    assert_eq!(count, 2);
    assert_eq!(label[0], label[2]);
    assert_ne!(label[0], label[3]);
    assert_eq!(label[0], 0, "the largest component is 0");
}

/// A small VAE of `latent` dimensions trained for `epochs` on 6,000 labelled samples of the
/// default scene.
fn small_vae(scene: &Scene, latent: usize, epochs: usize) -> sera_vae::FitOutcome {
    use sera_dataset::{DatasetSpec, Generator};
    let g = Generator::new(
        scene,
        DatasetSpec {
            samples: 6000,
            chunk_rows: 3000,
            ..DatasetSpec::default()
        },
    )
    .unwrap();
    let mut t = g.chunk(0);
    t.append(&g.chunk(1));
    let sera_dataset::VaeRows { rows, names, .. } = sera_dataset::vae_rows(&t, scene, 0).unwrap();
    let out = std::env::temp_dir().join(format!("sera-graph-vae-{}-{latent}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    sera_vae::fit(
        &sera_vae::FitRequest {
            rows: &rows,
            vae: sera_vae::VaeConfig {
                hidden: vec![64, 32, 16],
                latent,
                ..Default::default()
            },
            train: sera_vae::TrainConfig {
                epochs,
                ..Default::default()
            },
            joint_columns: names,
            provenance: serde_json::Value::Null,
            out: &out,
            resume: false,
        },
        &mut |_| {},
    )
    .unwrap()
}

#[test]
fn a_roadmap_built_from_a_trained_vae_is_connected_valid_and_checked() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let fit = small_vae(&scene, 2, 3);
    let bx = fit.card.latent_box.unwrap();
    // Sparse on purpose, so that the first round leaves several components.
    let settings = BuildSettings {
        samples: 150,
        k: 3,
        max_rounds: 10,
        ..BuildSettings::default()
    };
    let (map, report) = Builder::new(&fit.vae, &scene, 1)
        .unwrap()
        .build(&settings, bx)
        .unwrap();
    println!("{report:?}");
    assert!(
        report.initial_components > 1 && report.rounds >= 1,
        "{report:?}"
    );
    assert_connected_valid_and_free(&scene, &map, 7, 50);
    assert!(map.nodes.iter().all(|n| n.safe_prob > 0.5));
    // Settings and boxes that cannot be sampled are refused, not panicked on or looped in.
    let b = Builder::new(&fit.vae, &scene, 1).unwrap();
    for (s, bx, needle) in [
        (
            BuildSettings {
                k: 0,
                ..settings.clone()
            },
            bx,
            "k = 0",
        ),
        (settings.clone(), [1.0, 0.0, 1.0, 0.0], "min < max"),
        (
            settings.clone(),
            [-1e308, 1e308, -1e308, 1e308],
            "finite extent",
        ),
        (settings.clone(), [f64::NAN, 1.0, 0.0, 1.0], "finite"),
    ] {
        let e = b.build(&s, bx).unwrap_err().to_string();
        assert!(e.contains(needle), "{bx:?}: {e}");
    }
}

/// One component; every node inside arm_2's limits and free of the table and itself; every
/// `every`-th edge weighs its joint-space length and is free at `samples` + 1 states.
fn assert_connected_valid_and_free(scene: &Scene, map: &Roadmap, every: usize, samples: usize) {
    assert_eq!(components(map.nodes.len(), &map.edges).1, 1);
    let solo = scene.only_arm(1).unwrap();
    let mut ctx = QueryContext::new(&solo);
    for n in &map.nodes {
        scene.arms[1].robot.check_joints(&n.q).unwrap();
        assert!(!ctx.in_collision_with(&[&n.q], PairMask::ALL));
    }
    // Every edge really is free: sample it densely.
    for &(a, b, w) in map.edges.iter().step_by(every) {
        let (qa, qb) = (&map.nodes[a as usize].q, &map.nodes[b as usize].q);
        assert!((w - sera_graph::roadmap::distance(qa, qb)).abs() < 1e-12);
        for k in 0..=samples {
            let s = k as f64 / samples as f64;
            let q: Vec<f64> = qa.iter().zip(qb).map(|(x, y)| x + s * (y - x)).collect();
            assert!(!ctx.in_collision_with(&[&q], PairMask::ALL));
        }
    }
}

#[test]
fn a_blocked_stretch_is_repaired_locally_and_the_arm_node_stops() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let map = grid();
    let p = Planner::new(&map, &scene).unwrap();
    let n = map.nodes.len();
    // Along the bottom row from (0,0) to (8,0); block (4,0): the repair detours via row 1.
    let (_, path) = p.search(0, 8, &vec![false; n], true).unwrap();
    assert_eq!(path, (0..9).collect::<Vec<u32>>());
    let blocked = |i: usize| i == 4;
    let field = p.distance_field(8);
    let exact = Repair {
        local_expansions: 100,
        weight: 1.0,
        ..Repair::default()
    };
    let zero = |_: usize| 0.0;
    let h = |i: usize| field[i];
    let (repaired, local) = p.repair(&path, &blocked, &zero, &h, exact).unwrap();
    assert!(local, "a one-node gap is a local detour");
    assert_eq!(repaired.first(), Some(&0));
    assert_eq!(repaired.last(), Some(&8));
    assert!(!repaired.contains(&4));
    for w in repaired.windows(2) {
        let (x, y) = (w[0].min(w[1]), w[0].max(w[1]));
        assert!(
            map.edges.iter().any(|&(a, b, _)| a == x && b == y),
            "{repaired:?}"
        );
    }
    // Optimal around one node: two extra vertical steps.
    let cost: f64 = repaired
        .windows(2)
        .map(|w| {
            sera_graph::roadmap::distance(&map.nodes[w[0] as usize].q, &map.nodes[w[1] as usize].q)
        })
        .sum();
    assert!((cost - (8.0 * 0.3 + 2.0 * 0.2)).abs() < 1e-9);
    // A threat at the arm's own node is a protective stop, not a plan.
    assert!(p
        .repair(&path, &|i: usize| i == 0, &zero, &h, exact)
        .is_none());
    // Nothing blocked: the path is kept.
    assert_eq!(
        p.repair(&path, &|_: usize| false, &zero, &h, exact)
            .unwrap()
            .0,
        path
    );
}

#[test]
fn penalised_nodes_are_avoided_when_the_detour_is_worth_less_than_the_penalty() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let map = grid();
    let p = Planner::new(&map, &scene).unwrap();
    let n = map.nodes.len();
    let none = |_: usize| false;
    let zero = |_: usize| 0.0;
    // Along the middle row (y = 2) from x = 0 to x = 8; its cell x = 4 is "cramped".
    let (from, to, cramped) = (9 * 2, 9 * 2 + 8, 9 * 2 + 4);
    let (plain, path) = p
        .search_penalised(from, to, &none, &zero, &zero, usize::MAX)
        .unwrap();
    assert!((plain - 8.0 * 0.3).abs() < 1e-12);
    assert!(path.contains(&cramped));
    // A detour around one cell costs 2 × 0.2 more: a penalty of 0.5 makes it worth it…
    let pen = |i: usize| if i == cramped as usize { 0.5 } else { 0.0 };
    let (cost, path) = p
        .search_penalised(from, to, &none, &pen, &zero, usize::MAX)
        .unwrap();
    assert!(!path.contains(&cramped), "{path:?}");
    assert!((cost - (8.0 * 0.3 + 2.0 * 0.2)).abs() < 1e-12);
    // …a penalty of 0.3 does not, and the cost then includes it.
    let pen = |i: usize| if i == cramped as usize { 0.3 } else { 0.0 };
    let (cost, path) = p
        .search_penalised(from, to, &none, &pen, &zero, usize::MAX)
        .unwrap();
    assert!(path.contains(&cramped));
    assert!((cost - (8.0 * 0.3 + 0.3)).abs() < 1e-12);
    // Zero penalties: the same cost as the plain A*.
    let (c, _) = p.search(from, to, &vec![false; n], true).unwrap();
    assert!((c - plain).abs() < 1e-12);
}

#[test]
fn a_joint_space_roadmap_is_connected_valid_and_checked() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let map = sera_graph::roadmap::joint_space_roadmap(&scene, 1, 600, 8, 3).unwrap();
    assert!(map.nodes.len() > 200, "{} nodes", map.nodes.len());
    assert_connected_valid_and_free(&scene, &map, 11, 40);
    assert!(map.nodes.iter().all(|n| n.latent[0].is_nan()));
    // Same seed, same roadmap.
    let again = sera_graph::roadmap::joint_space_roadmap(&scene, 1, 600, 8, 3).unwrap();
    assert_eq!(again.edges, map.edges);
}

#[test]
fn the_two_level_classification_agrees_with_the_single_threat_tests() {
    use rand::{Rng, SeedableRng};
    use sera_graph::threat::{LazyClass, NodeSpheres};
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let map = sera_graph::roadmap::joint_space_roadmap(&scene, 1, 300, 6, 5).unwrap();
    let spheres = NodeSpheres::new(&scene, &map);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let (mut n_blocked, mut n_cramped) = (0, 0);
    for _ in 0..20 {
        let points: Vec<nalgebra::Point3<f64>> = (0..5)
            .map(|_| {
                nalgebra::Point3::new(
                    rng.random_range(0.1..0.6),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(0.0..0.4),
                )
            })
            .collect();
        let hard: Vec<f64> = (0..5).map(|_| rng.random_range(0.0..0.1)).collect();
        let soft: Vec<f64> = hard
            .iter()
            .map(|h| h + rng.random_range(0.0..0.1))
            .collect();
        let class = LazyClass::new(
            &spheres,
            &points,
            hard.clone(),
            soft.clone(),
            map.nodes.len(),
        );
        for i in 0..map.nodes.len() {
            let expect = if spheres.threatened_each(i, &points, &hard) {
                2
            } else if spheres.threatened_each(i, &points, &soft) {
                1
            } else {
                0
            };
            assert_eq!(class.class(i), expect, "node {i}");
            n_blocked += usize::from(expect == 2);
            n_cramped += usize::from(expect == 1);
        }
    }
    assert!(n_blocked > 0 && n_cramped > 0, "{n_blocked} {n_cramped}");
}

#[test]
fn a_decoded_roadmap_takes_any_latent_dimension_and_the_latent_roadmap_only_two() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let fit = small_vae(&scene, 3, 2);
    let b = Builder::new(&fit.vae, &scene, 1).unwrap();
    let err = b
        .build(&BuildSettings::default(), [-1.0, 1.0, -1.0, 1.0])
        .unwrap_err()
        .to_string();
    assert!(err.contains("2-D latent") && err.contains('3'), "{err}");
    let map = b.decoded(400, 5, 7).unwrap();
    assert!(map.nodes.len() > 50, "{} nodes", map.nodes.len());
    assert_connected_valid_and_free(&scene, &map, 5, 50);
    assert!(map
        .nodes
        .iter()
        .all(|n| n.safe_prob > 0.5 && n.latent[0].is_nan()));
    // Seeded: the same seed, the same roadmap; another seed, another (latents are NaN,
    // so compare the configurations and edges).
    let key = |m: &Roadmap| {
        (
            m.nodes.iter().map(|n| n.q.clone()).collect::<Vec<_>>(),
            m.edges.clone(),
        )
    };
    assert_eq!(key(&b.decoded(400, 5, 7).unwrap()), key(&map));
    assert_ne!(key(&b.decoded(400, 5, 8).unwrap()), key(&map));
}
