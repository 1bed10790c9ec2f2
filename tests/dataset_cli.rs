//! `sera generate` / `sera dataset merge` end to end, and the files opened by pandas and
//! polars (Python; `.ci/run` installs them).

use std::path::PathBuf;
use std::process::Command;

fn sera(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sera"))
        .args(args)
        .output()
        .expect("run sera")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sera-dscli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn pandas_and_polars_read_what_sera_writes() {
    let (pq, csv) = (tmp("pq"), tmp("csv"));
    for (dir, extra) in [(&pq, None), (&csv, Some("--csv"))] {
        let d = dir.display().to_string();
        let mut args = vec![
            "generate",
            "--samples",
            "3000",
            "--seed",
            "3",
            "--chunk-rows",
            "1000",
            "--out",
            &d,
        ];
        args.extend(extra);
        let o = sera(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8_lossy(&o.stdout);
        assert!(
            out.contains("3000 rows") && out.contains("colliding rows"),
            "{out}"
        );
    }
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(pq.join("meta.json")).unwrap()).unwrap();
    let colliding = meta["counts"]["colliding"].as_u64().unwrap();
    let script = format!(
        r#"
import json, pandas as pd, polars as pl
a = pd.read_parquet("{p}/samples.parquet")
b = pd.read_csv("{c}/samples.csv")
c = pl.read_parquet("{p}/samples.parquet")
assert a.shape == b.shape == c.shape == (3000, 33), (a.shape, b.shape, c.shape)
assert list(a.columns) == list(b.columns) == c.columns
assert a["arm_2_joint6"].dtype == "float64" and a["flag"].dtype == "int32"
pd.testing.assert_frame_equal(a.drop(columns=["contact_link", "other_link"]), b.drop(columns=["contact_link", "other_link"]), check_dtype=False)
assert (a.contact_link == b.contact_link).all()
print(json.dumps({{"colliding": int((a.flag == 0).sum()), "polars_colliding": int((c["flag"] == 0).sum())}}))
"#,
        p = pq.display(),
        c = csv.display()
    );
    let o = Command::new("python3")
        .arg("-c")
        .arg(&script)
        .output()
        .expect("python3");
    assert!(
        o.status.success(),
        "pandas/polars could not read the files (install: pip install pandas pyarrow polars):\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let got: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(got["colliding"].as_u64().unwrap(), colliding);
    assert_eq!(got["polars_colliding"].as_u64().unwrap(), colliding);
}

#[test]
fn shards_via_the_cli_merge_into_the_single_run_file() {
    let single = tmp("single");
    let s = single.display().to_string();
    assert!(sera(&[
        "generate",
        "--samples",
        "2500",
        "--chunk-rows",
        "500",
        "--out",
        &s
    ])
    .status
    .success());
    let mut dirs = Vec::new();
    for i in 0..2 {
        let d = tmp(&format!("shard{i}"));
        let shard = format!("{i}/2");
        let ds = d.display().to_string();
        let o = sera(&[
            "generate",
            "--samples",
            "2500",
            "--chunk-rows",
            "500",
            "--shard",
            &shard,
            "--out",
            &ds,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        dirs.push(ds);
    }
    let merged = tmp("merged");
    let m = merged.display().to_string();
    let o = sera(&["dataset", "merge", &dirs[1], &dirs[0], "--out", &m]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read(single.join("samples.parquet")).unwrap(),
        std::fs::read(merged.join("samples.parquet")).unwrap()
    );
}

#[test]
fn bad_generate_settings_are_clear_errors() {
    let d = tmp("bad");
    let ds = d.display().to_string();
    for (args, needle) in [
        (
            vec!["generate", "--samples", "0", "--out", &ds],
            "'samples' = 0",
        ),
        (
            vec!["generate", "--shard", "3/2", "--out", &ds],
            "0 <= i < n",
        ),
        (
            vec!["generate", "--conflict-probability", "1.5", "--out", &ds],
            "conflict_probability",
        ),
        (
            vec!["generate", "--scene", "builtin:nope", "--out", &ds],
            "unknown builtin scene",
        ),
        // Once a hang: the steps per motion wrapped to 0 and no row was ever added.
        (
            vec!["generate", "--sample-period", "1e-300", "--out", &ds],
            "'sample_period_s' = 1e-300",
        ),
        (
            vec!["generate", "--joint-speed", "1e-300", "--out", &ds],
            "'joint_speed_rad_s' = 1e-300",
        ),
        // Once a 0-row "complete" shard: i * chunks overflowed.
        (
            vec![
                "generate",
                "--shard",
                "18446744073709551614/18446744073709551615",
                "--out",
                &ds,
            ],
            "would leave shards empty",
        ),
        // Once an endless loop over 10^15 chunks.
        (
            vec!["generate", "--samples", "10000000000000", "--out", &ds],
            "at most 10^12",
        ),
        // Placement settings out of range (issue 15), refused before the dataset is read.
        (
            vec!["place-sensors", "--data", &ds, "--target-share", "2"],
            "'target_share' = 2",
        ),
        (
            vec!["place-sensors", "--data", &ds, "--grid", "0"],
            "'grid' = 0",
        ),
        (
            vec!["place-sensors", "--data", &ds, "--detection-range=-1"],
            "'detection_range' = -1",
        ),
        (
            vec!["place-sensors", "--data", &ds, "--max-sensors", "0"],
            "'max_sensors' = 0",
        ),
    ] {
        let o = sera(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // A finished dataset is not overwritten.
    assert!(sera(&["generate", "--samples", "100", "--out", &ds])
        .status
        .success());
    let o = sera(&["generate", "--samples", "100", "--out", &ds]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already holds a finished dataset"));
}

#[test]
fn place_sensors_writes_sensors_report_and_plots() {
    let data = tmp("place");
    let d = data.display().to_string();
    assert!(
        sera(&["generate", "--samples", "40000", "--seed", "5", "--out", &d])
            .status
            .success()
    );
    let out = data.join("sensors.json");
    let o = sera(&[
        "place-sensors",
        "--data",
        &d,
        "--out",
        &out.display().to_string(),
        "--max-events",
        "300",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        stdout.contains("greedy coverage") && stdout.contains("paper"),
        "{stdout}"
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let methods = r["methods"].as_array().unwrap();
    assert_eq!(methods.len(), 2);
    for m in methods {
        for key in ["train_curve", "test_curve"] {
            let c: Vec<f64> = serde_json::from_value(m[key].clone()).unwrap();
            assert!(
                c.windows(2).all(|w| w[1] >= w[0]),
                "{key} not monotone: {c:?}"
            );
            assert!(c.iter().all(|v| (0.0..=1.0).contains(v)));
        }
    }
    assert_eq!(methods[1]["sensors"].as_array().unwrap().len(), 12);
    let sensors = r["sensors"].as_array().unwrap();
    assert!(!sensors.is_empty() && sensors.len() <= 12);
    assert!(sensors.iter().all(|s| s["arm"] == "arm_2"));
    let plots = data.join("sensors_plots");
    let png = std::fs::read(plots.join("coverage.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let faces = std::fs::read_dir(&plots).unwrap().filter(|e| {
        e.as_ref()
            .unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with("face_arm_2_link3")
    });
    assert!(
        faces.count() >= 4,
        "the paper's four long faces of link3 are plotted"
    );
    // A dataset directory that is not one: a clear error.
    let o = sera(&[
        "place-sensors",
        "--data",
        "/nonexistent",
        "--out",
        "/tmp/x.json",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent"));
}

#[test]
fn train_then_evaluate_vae_from_the_cli() {
    let data = tmp("vae-data");
    let d = data.display().to_string();
    assert!(
        sera(&["generate", "--samples", "20000", "--seed", "9", "--out", &d])
            .status
            .success()
    );
    let model = tmp("vae-model");
    let m = model.display().to_string();
    let o = sera(&[
        "train", "--data", &d, "--out", &m, "--epochs", "2", "--hidden", "64,32,16",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("epoch   2:") && err.contains("samples/s"),
        "{err}"
    );
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("config.json")).unwrap()).unwrap();
    assert_eq!(card["vae"]["hidden"], serde_json::json!([64, 32, 16]));
    assert_eq!(card["joint_columns"][11], "arm_2_joint6");
    assert_eq!(card["provenance"]["rows"], 20000);
    let o = sera(&["evaluate-vae", "--model", &m, "--data", &d, "--grid", "60"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("evaluation.json")).unwrap())
            .unwrap();
    assert_eq!(r["rows"], 2000);
    for k in ["accuracy", "colliding_precision", "colliding_recall"] {
        let v = r[k].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{k} = {v}");
    }
    assert_eq!(r["rmse_rad_per_arm"].as_array().unwrap().len(), 2);
    for f in ["latent.png", "latent_grid.png"] {
        assert_eq!(&std::fs::read(model.join(f)).unwrap()[1..4], b"PNG");
    }
    // Another dataset than the training one: refused, since its split is not held out.
    let other = tmp("vae-other");
    let od = other.display().to_string();
    assert!(sera(&["generate", "--samples", "5000", "--out", &od])
        .status
        .success());
    let o = sera(&["evaluate-vae", "--model", &m, "--data", &od]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("trained on 20000 rows"));
    // A model dir that is not one.
    let o = sera(&["evaluate-vae", "--model", "/nonexistent", "--data", &d]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bench_vae_reports_the_throughputs() {
    let o = sera(&[
        "bench",
        "vae",
        "--json",
        "--decode-batch",
        "20000",
        "--train-rows",
        "5000",
        "--runs",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(b["decode_points_per_s"].as_f64().unwrap() > 0.0);
    assert!(b["train_samples_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(b["decoder_macs_per_point"], 143_550); // {2,100,250,450,13}: 287 kFLOP per point
}

#[test]
fn build_graph_and_plan_from_the_cli() {
    let data = tmp("g-data");
    let d = data.display().to_string();
    assert!(
        sera(&["generate", "--samples", "20000", "--seed", "4", "--out", &d])
            .status
            .success()
    );
    let model = tmp("g-model");
    let m = model.display().to_string();
    assert!(
        sera(&["train", "--data", &d, "--out", &m, "--epochs", "3", "--hidden", "64,32,16"])
            .status
            .success()
    );
    let graph = tmp("g-graph");
    let g = graph.display().to_string();
    let o = sera(&[
        "build-graph",
        "--model",
        &m,
        "--out",
        &g,
        "--samples",
        "2000",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(graph.join("graph.json")).unwrap()).unwrap();
    assert!(summary["nodes"].as_u64().unwrap() > 100);
    assert_eq!(summary["components"], 1);
    for f in ["roadmap.safetensors", "graph.png", "path.png"] {
        assert!(graph.join(f).exists(), "{f}");
    }
    // The VAE-free ablation roadmap has as many nodes (within 3%) and is connected.
    let js = tmp("g-graph-js");
    let o = sera(&[
        "build-graph",
        "--model",
        &m,
        "--out",
        &js.display().to_string(),
        "--samples",
        "2000",
        "--joint-space",
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let jsum: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(js.join("graph.json")).unwrap()).unwrap();
    let (n_latent, n_joint) = (
        summary["nodes"].as_u64().unwrap() as f64,
        jsum["nodes"].as_u64().unwrap() as f64,
    );
    assert!(
        (n_joint - n_latent).abs() <= 0.03 * n_latent,
        "{n_joint} vs {n_latent}"
    );
    let map = sera_graph::Roadmap::load(&js.join("roadmap.safetensors")).unwrap();
    assert_eq!(
        sera_graph::roadmap::components(map.nodes.len(), &map.edges).1,
        1
    );
    assert!(map.nodes.iter().all(|n| n.latent[0].is_nan()));
    let o = sera(&[
        "plan",
        "--graph",
        &g,
        "--model",
        &m,
        "--goal-xyz",
        "0.35,0.1,0.2",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let p: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(p["plan"]["status"], "solved");
    assert!(p["duration_s"].as_f64().unwrap() > 0.0);
    // Closed-loop episodes write their traces; the outcome line is printed per seed.
    let runs = tmp("g-runs");
    let r = runs.display().to_string();
    let o = sera(&[
        "run",
        "--model",
        &m,
        "--graph",
        &g,
        "--episodes",
        "2",
        "--mode",
        "b",
        "--behaviour",
        "random",
        "--out",
        &r,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("2 episodes:") && out.contains("seed 0:"),
        "{out}"
    );
    let ep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs.join("episode_0.json")).unwrap())
            .unwrap();
    assert_eq!(ep["scenario"]["arm2_targets"].as_array().unwrap().len(), 3);
    assert!(
        ["success", "collision", "timeout"].contains(&ep["result"]["outcome"].as_str().unwrap())
    );
    assert!(!ep["result"]["trace"].as_array().unwrap().is_empty());
    // The summary agrees with the episodes; the traces open as CSV; the plots exist.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs.join("summary.json")).unwrap()).unwrap();
    let outcomes: Vec<String> = (0..2)
        .map(|s| {
            let e: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(runs.join(format!("episode_{s}.json"))).unwrap(),
            )
            .unwrap();
            e["result"]["outcome"].as_str().unwrap().to_string()
        })
        .collect();
    let successes = outcomes.iter().filter(|o| *o == "success").count();
    assert_eq!(summary["episodes"], 2);
    assert_eq!(summary["success"].as_u64().unwrap() as usize, successes);
    let csv = std::fs::read_to_string(runs.join("episode_0.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    assert!(header.contains(&"arm_2_joint6") && header.contains(&"clearance_m"));
    assert_eq!(
        csv.lines().count() - 1,
        ep["result"]["trace"].as_array().unwrap().len()
    );
    for f in ["episode_0_latent.png", "episode_0_clearance.png"] {
        assert!(std::fs::metadata(runs.join(f)).unwrap().len() > 1000, "{f}");
    }
    // MPNet's model, made by its own command; its card records how.
    let mp = tmp("g-mpnet");
    let o = sera(&[
        "train-mpnet",
        "--out",
        &mp.display().to_string(),
        "--demos",
        "40",
        "--epochs",
        "3",
        "--seed",
        "5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(mp.join("mpnet.json")).unwrap()).unwrap();
    assert!(card["provenance"]["command"]
        .as_str()
        .unwrap()
        .contains("train-mpnet"));
    assert_eq!(card["provenance"]["seed"], 5);
    assert!(card["provenance"]["demos"].as_u64().unwrap() >= 30);
    assert_eq!(card["report"]["train_loss"].as_array().unwrap().len(), 3);
    assert!(
        std::fs::metadata(mp.join("mpnet.safetensors"))
            .unwrap()
            .len()
            > 10_000
    );
    // Asking for MPNet without its model is a clear error.
    let o = sera(&["run", "--model", &m, "--graph", &g, "--method", "mpnet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--mpnet"));
    // Table 1 end to end on a tiny configuration: its JSON and its markdown agree.
    let t1 = tmp("g-table1");
    let o = sera(&[
        "bench",
        "table1",
        "--model",
        &m,
        "--graph",
        &g,
        "--trials",
        "1",
        "--methods",
        "sera,drrt,mpnet",
        "--mpnet",
        &mp.display().to_string(),
        "--out",
        &t1.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(t1.join("table1.md")).unwrap();
    let tj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(t1.join("table1.json")).unwrap()).unwrap();
    let episodes = tj["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 3 * 2 * 3, "methods × modes × behaviours");
    let label = |method: &str| match method {
        "sera" => "SERA (sera)",
        "drrt" => "Dynamic RRT* (sera)",
        _ => "MPNet (sera)",
    };
    for cell in tj["cells"].as_array().unwrap() {
        let (method, mode) = (
            cell["method"].as_str().unwrap(),
            cell["mode"].as_str().unwrap(),
        );
        // Which episodes the cell pools: one behaviour, or the paper's scripted + random.
        let scope = &cell["scope"];
        let pick = |e: &serde_json::Value| -> bool {
            let b = e["behaviour"].as_str().unwrap();
            match scope.as_str() {
                Some("paper") => b != "adversarial",
                Some("paper_certified") => b != "adversarial" && e["certified"] == true,
                _ => scope["behaviour"] == b,
            }
        };
        let eps: Vec<&serde_json::Value> = episodes
            .iter()
            .filter(|e| e["method"] == method && e["mode"] == mode && pick(e))
            .collect();
        assert_eq!(
            cell["episodes"].as_u64().unwrap() as usize,
            eps.len(),
            "{cell}"
        );
        let ok = eps.iter().filter(|e| e["outcome"] == "success").count();
        let sr = 100.0 * ok as f64 / eps.len().max(1) as f64;
        assert!((cell["success_ratio"].as_f64().unwrap() * 100.0 - sr).abs() < 1e-9);
        if let Some(b) = scope["behaviour"].as_str() {
            let line = md
                .lines()
                .find(|l| {
                    l.starts_with(&format!(
                        "| {} | {mode} | {b} | {} |",
                        label(method),
                        eps.len()
                    ))
                })
                .unwrap_or_else(|| panic!("no detail row for {method} {mode} {b}\n{md}"));
            assert!(line.contains(&format!("| {sr:.1} |")), "{line} vs {sr}");
        }
    }
    assert!(md.contains("*paper:* SERA | 5.3 | 9.1 | 99.6 | 95.3"));
    assert!(md.contains("*paper:* MPNet | 22.6 | 25.4 | 85.1 | 82.5"));
    assert!(md.contains("## Stress: an adversarial arm_1"), "{md}");
    // The records hold what outside tools read: the shared checker accepts them.
    let check = std::path::Path::new("../shared/tools/check_table1.py");
    if check.exists() {
        let o = Command::new("python3")
            .arg(check)
            .arg(t1.join("table1.json"))
            .output()
            .expect("python3");
        assert!(
            o.status.success(),
            "check_table1.py: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    for f in ["sr.png", "t.png", "t_star.png"] {
        assert!(std::fs::metadata(t1.join(f)).unwrap().len() > 1000, "{f}");
    }
    // A goal out of reach is a clear error.
    let o = sera(&[
        "plan",
        "--graph",
        &g,
        "--model",
        &m,
        "--goal-xyz",
        "3,0,0.2",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("unreachable"));
}
