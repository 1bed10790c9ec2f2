//! The `sera` binary end to end: outputs against independent truth, and every kind of bad
//! input ending in a clear message and exit status 2 — never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sera(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sera"))
        .args(args)
        .output()
        .expect("run sera")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts exit status 2, no panic, and that stderr contains every `needle`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let o = sera(args);
    let err = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "args {args:?}: status {:?}, stderr {err}",
        o.status
    );
    assert!(!err.contains("panicked"), "panic for {args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "args {args:?}: stderr lacks '{n}':\n{err}");
    }
}

/// The shipped demo models: the scene and latent map, the latent roadmap, sera's 6-D one.
const DEMO_MODELS: [&str; 6] = [
    "--model",
    "assets/demo/model",
    "--graph",
    "assets/demo/graph",
    "--sera-graph",
    "assets/demo/graph-6d",
];

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sera-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn shared(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared")
        .join(rel);
    assert!(p.exists(), "{} not found", p.display());
    p
}

#[test]
fn fk_json_matches_the_reference_file() {
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(shared("robots/manipulator_h/fk_reference.json")).unwrap(),
    )
    .unwrap();
    let sample = &reference["samples"][3];
    let q: Vec<String> = sample["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| format!("{}", v.as_f64().unwrap()))
        .collect();
    let o = sera(&[
        "fk",
        "--robot",
        "builtin:manipulator_h",
        "--q",
        &q.join(","),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let got: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(got["joint_names"], reference["joint_names"]);
    for (name, pose) in sample["links"].as_object().unwrap() {
        for key in ["xyz", "xyzw"] {
            let (a, b) = (
                got["links"][name][key].as_array().unwrap(),
                pose[key].as_array().unwrap(),
            );
            for (x, y) in a.iter().zip(b) {
                assert!(
                    (x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < 1e-9,
                    "{name} {key}"
                );
            }
        }
    }
}

#[test]
fn ik_reaches_what_fk_says() {
    let o = sera(&["ik", "--xyz", "0.3,0.1,0.25", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let sol: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let q: Vec<String> = sol["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.to_string())
        .collect();
    let o = sera(&["fk", "--q", &q.join(","), "--json"]);
    let fk: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let p = fk["links"]["end_link"]["xyz"].as_array().unwrap();
    for (got, want) in p.iter().zip([0.3, 0.1, 0.25]) {
        assert!((got.as_f64().unwrap() - want).abs() < 1e-4);
    }
    fails_with(
        &["ik", "--xyz", "2,0,0.5"],
        &["unreachable", "best position error"],
    );
}

#[test]
fn check_and_export_agree_with_each_other() {
    let o = sera(&[
        "check",
        "--q1",
        "0,0,0,0,0,0",
        "--q2",
        "0,0,0,0,0,0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let c: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(c["in_collision"], true); // the forearms overlap at q = 0 (SPEC geometry)
    let o = sera(&[
        "check",
        "--q1",
        "1.2,0,0,0,0,0",
        "--q2",
        "1.2,0,0,0,0,0",
        "--json",
    ]);
    let c: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(c["in_collision"], false);
    assert!(c["clearance"]["distance_m"].as_f64().unwrap() > 0.0);
    assert!(c["clearance"]["closest"]["a_in_link"].is_array());

    let o = sera(&[
        "scene",
        "export",
        "--q1",
        "0,0,0,0,0,0",
        "--q2",
        "0,0,0,0,0,0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let shapes = e["shapes"].as_array().unwrap();
    assert_eq!(shapes.len(), 15); // 7 links per arm + the table
    let table = shapes.iter().find(|s| s["owner"] == "table").unwrap();
    assert_eq!(table["type"], "box");
    assert_eq!(table["size"], serde_json::json!([1.4, 1.0, 0.05]));
    // arm_2/link1's box centre: base at x = 0.70, box centre 0.063 up.
    let l1 = shapes.iter().find(|s| s["owner"] == "arm_2/link1").unwrap();
    let xyz: Vec<f64> = serde_json::from_value(l1["xyz"].clone()).unwrap();
    assert!((xyz[0] - 0.70).abs() < 1e-12 && (xyz[2] - 0.063).abs() < 1e-12);
}

#[test]
fn bench_geometry_prints_one_json_object() {
    let o = sera(&[
        "bench",
        "geometry",
        "--json",
        "--pool",
        "64",
        "--batches",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    for k in [
        "fk_per_s",
        "collision_checks_per_s",
        "clearance_queries_per_s",
    ] {
        assert!(b[k].as_f64().unwrap() > 0.0, "{k}");
    }
}

// ---- bad input: one test per case ----

#[test]
fn malformed_urdf_names_file_and_line() {
    let d = temp_dir("malformed");
    let f = write(
        &d,
        "bad.urdf",
        "<robot name=\"r\">\n  <link name=\"a\">\n  </joint>\n</robot>\n",
    );
    fails_with(
        &["fk", "--robot", &f, "--q", "0"],
        &["bad.urdf:3", "malformed URDF XML"],
    );
}

#[test]
fn truncated_urdf_names_file() {
    let d = temp_dir("truncated");
    let full = std::fs::read_to_string(shared("robots/manipulator_h/manipulator_h.urdf")).unwrap();
    let f = write(&d, "cut.urdf", &full[..full.len() / 2]);
    fails_with(
        &["fk", "--robot", &f, "--q", "0,0,0,0,0,0"],
        &["cut.urdf", "malformed URDF XML"],
    );
}

#[test]
fn invalid_urdf_element_is_named() {
    let d = temp_dir("invalid");
    let f = write(
        &d,
        "nochild.urdf",
        "<robot name=\"r\">\n<link name=\"a\"/>\n<link name=\"b\"/>\n<joint name=\"j\" type=\"revolute\">\n<parent link=\"a\"/>\n<limit lower=\"-1\" upper=\"1\" velocity=\"1\" effort=\"1\"/>\n</joint>\n</robot>\n",
    );
    fails_with(
        &["fk", "--robot", &f, "--q", "0"],
        &["nochild.urdf:4", "<joint name=\"j\">", "missing <child"],
    );
    let g = write(
        &d,
        "nan.urdf",
        "<robot name=\"r\">\n<link name=\"a\"/>\n<link name=\"b\"/>\n<joint name=\"j\" type=\"revolute\">\n<parent link=\"a\"/><child link=\"b\"/>\n<origin xyz=\"0 0 zero\"/>\n<limit lower=\"-1\" upper=\"1\" velocity=\"1\" effort=\"1\"/>\n</joint>\n</robot>\n",
    );
    fails_with(
        &["fk", "--robot", &g, "--q", "0"],
        &["nan.urdf:6", "'xyz'", "zero"],
    );
    // Issue 15: a joint that cannot move, and a number urdf-rs would report at line 0.
    let v = write(
        &d,
        "velocity.urdf",
        "<robot name=\"r\">\n<link name=\"a\"/>\n<link name=\"b\"/>\n<joint name=\"j\" type=\"revolute\">\n<parent link=\"a\"/><child link=\"b\"/>\n<limit lower=\"-1\" upper=\"1\" velocity=\"0\" effort=\"1\"/>\n</joint>\n</robot>\n",
    );
    fails_with(
        &["fk", "--robot", &v, "--q", "0"],
        &["velocity.urdf:6", "velocity = 0", "must be > 0"],
    );
    let m = write(
        &d,
        "mass.urdf",
        "<robot name=\"r\">\n<link name=\"a\">\n<inertial><mass value=\"heavy\"/></inertial>\n</link>\n</robot>\n",
    );
    fails_with(
        &["fk", "--robot", &m, "--q", ""],
        &["mass.urdf:3", "'value'", "heavy"],
    );
}

#[test]
fn missing_mesh_names_the_mesh_and_the_link() {
    let d = temp_dir("mesh");
    let f = write(
        &d,
        "mesh.urdf",
        "<robot name=\"r\">\n<link name=\"a\"><collision><geometry><mesh filename=\"meshes/nowhere.stl\"/></geometry></collision></link>\n</robot>\n",
    );
    fails_with(
        &["fk", "--robot", &f, "--q", ""],
        &["mesh.urdf", "link 'a'", "meshes/nowhere.stl", "not found"],
    );
}

#[test]
fn unknown_builtin_lists_the_available_ones() {
    fails_with(
        &["fk", "--robot", "builtin:nope", "--q", "0"],
        &["unknown builtin robot 'nope'", "manipulator_h"],
    );
    fails_with(
        &["check", "--scene", "builtin:nope", "--q1", "0"],
        &["unknown builtin scene 'nope'", "dual_manipulator_h"],
    );
}

#[test]
fn wrong_joint_count_says_how_many() {
    fails_with(
        &["fk", "--q", "0,0,0"],
        &["expects 6 joint values", "got 3", "joint1"],
    );
    fails_with(
        &["check", "--q1", "0,0,0,0,0,0", "--q2", "0,0"],
        &["arm 'arm_2'", "expects 6", "got 2"],
    );
    fails_with(
        &["check", "--q1", "0,0,0,0,0,0"],
        &["2 arms but 1 joint vectors"],
    );
}

#[test]
fn nan_and_infinity_are_rejected_by_joint() {
    fails_with(
        &["fk", "--q", "0,0,NaN,0,0,0"],
        &["joint 'joint3'", "not a finite number"],
    );
    fails_with(
        &["check", "--q1", "0,0,0,0,0,inf", "--q2", "0,0,0,0,0,0"],
        &["arm 'arm_1'", "joint 'joint6'", "inf"],
    );
    fails_with(
        &["fk", "--q", "0,0,abc,0,0,0"],
        &["--q", "element 3", "'abc'"],
    );
    fails_with(
        &["ik", "--xyz", "0.3,nan,0.2"],
        &["--xyz", "not a finite number"],
    );
}

#[test]
fn values_outside_limits_name_joint_value_and_limit() {
    fails_with(
        &["fk", "--q", "0,2.0,0,0,0,0"],
        &["joint 'joint2'", "value 2", "[-1.570796327, 1.570796327]"],
    );
    fails_with(
        &["ik", "--xyz", "0.3,0,0.2", "--start", "0,0,0,0,0,-1.6"],
        &["joint 'joint6'", "-1.6"],
    );
}

#[test]
fn unknown_toml_key_is_named() {
    let d = temp_dir("toml");
    let f = write(
        &d,
        "scene.toml",
        "name = \"s\"\n[[arm]]\nname = \"arm_1\"\nurdf = \"builtin:manipulator_h\"\nposition = [0, 0, 0]\n",
    );
    fails_with(
        &["check", "--scene", &f, "--q1", "0,0,0,0,0,0"],
        &["scene.toml", "unknown field `position`", "line 5"],
    );
    let g = write(&d, "broken.toml", "name = \"s\"\n[[arm]\n");
    fails_with(
        &["check", "--scene", &g, "--q1", "0,0,0,0,0,0"],
        &["broken.toml"],
    );
    let h = write(
        &d,
        "badbox.toml",
        "name = \"s\"\n[[arm]]\nname = \"arm_1\"\nurdf = \"builtin:manipulator_h\"\n[[box]]\nname = \"b\"\nsize = [1, -1, 1]\n",
    );
    fails_with(
        &["check", "--scene", &h, "--q1", "0,0,0,0,0,0"],
        &["box[0].size", "positive"],
    );
    fails_with(
        &["check", "--scene", "/no/such/scene.toml", "--q1", "0"],
        &["/no/such/scene.toml"],
    );
}

#[test]
fn table1_shards_merge_into_the_whole_table_and_bad_shards_are_refused() {
    let model = "assets/demo/model";
    let dirs: Vec<PathBuf> = (0..2).map(|i| temp_dir(&format!("shard{i}"))).collect();
    for (i, d) in dirs.iter().enumerate() {
        let shard = format!("{i}/2");
        let o = sera(&[
            "bench",
            "table1",
            "--model",
            model,
            "--methods",
            "omniscient",
            "--behaviours",
            "scripted",
            "--trials",
            "3",
            "--seed",
            "1000",
            "--time-limit",
            "15",
            "--shard",
            &shard,
            "--out",
            &d.display().to_string(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let merged = temp_dir("merged");
    let m = merged.display().to_string();
    let (a, b) = (dirs[0].display().to_string(), dirs[1].display().to_string());
    let o = sera(&["bench", "table1", "--merge", &a, &b, "--out", &m]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("table1.json")).unwrap())
            .unwrap();
    let eps = t["episodes"].as_array().unwrap();
    // 2 modes × 3 seeds, in canonical order (mode, then seed), each once.
    let keys: Vec<(String, u64)> = eps
        .iter()
        .map(|e| {
            (
                e["mode"].as_str().unwrap().to_string(),
                e["seed"].as_u64().unwrap(),
            )
        })
        .collect();
    let want: Vec<(String, u64)> = ["A", "B"]
        .iter()
        .flat_map(|m| (1000..1003).map(move |s| (m.to_string(), s)))
        .collect();
    assert_eq!(keys, want);
    for e in eps {
        assert_eq!(e["time_limit_s"], 15.0);
        assert_eq!(e["method"], "omniscient");
    }
    assert_eq!(t["time_limit_s"], 15.0);
    assert_eq!(t["merged_from"].as_array().unwrap().len(), 2);
    // Each record is the shard's own, unchanged.
    for d in &dirs {
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("table1.json")).unwrap()).unwrap();
        for e in s["episodes"].as_array().unwrap() {
            assert!(eps.contains(e), "{e}");
        }
    }
    assert!(std::fs::read_to_string(merged.join("table1.md"))
        .unwrap()
        .contains("Merged from 2 shards"));
    // One shard alone, the same shard twice, or a bad shard text: clear errors.
    fails_with(
        &["bench", "table1", "--merge", &a, "--out", &m],
        &["shard 1/2 is missing"],
    );
    fails_with(
        &["bench", "table1", "--merge", &a, &a, "--out", &m],
        &["given twice"],
    );
    fails_with(
        &[
            "bench", "table1", "--model", model, "--shard", "2/2", "--out", &m,
        ],
        &["--shard 2/2"],
    );
    fails_with(
        &[
            "bench",
            "table1",
            "--model",
            model,
            "--methods",
            "sera",
            "--out",
            &m,
        ],
        &["--graph"],
    );
    fails_with(
        &[
            "bench",
            "table1",
            "--model",
            model,
            "--time-limit",
            "0",
            "--methods",
            "omniscient",
            "--out",
            &m,
        ],
        &["time limit"],
    );
}

/// Issue 15: episode counts and seeds that would run nothing (0 trials, seeds past
/// u64::MAX that wrapped to an empty range) are refused, not run as an empty success.
#[test]
fn empty_or_overflowing_episode_ranges_are_refused() {
    let model = "assets/demo/model".to_string();
    let graph = "assets/demo/graph".to_string();
    fails_with(
        &[
            "run",
            "--model",
            &model,
            "--graph",
            &graph,
            "--seed",
            "18446744073709551615",
            "--episodes",
            "2",
            "--no-certify",
        ],
        &["past the largest seed"],
    );
    fails_with(
        &[
            "run",
            "--model",
            &model,
            "--graph",
            &graph,
            "--episodes",
            "0",
            "--no-certify",
        ],
        &["0 trials"],
    );
    fails_with(
        &[
            "run",
            "--model",
            &model,
            "--graph",
            &graph,
            "--episodes",
            "1000000000000",
            "--no-certify",
        ],
        &["at most 10^7"],
    );
    let out = temp_dir("trials0").display().to_string();
    fails_with(
        &[
            "bench",
            "table1",
            "--model",
            &model,
            "--graph",
            &graph,
            "--methods",
            "sera",
            "--trials",
            "0",
            "--out",
            &out,
        ],
        &["0 trials"],
    );
}

/// Issue 15: a write that fails (a full disk; here the temporary name is taken by a
/// directory) is an error naming the file, and nothing is left under the file's name.
#[test]
fn a_failed_episode_write_names_the_file_and_leaves_no_truncated_file() {
    let out = temp_dir("write-fails");
    std::fs::create_dir_all(out.join("episode_0.csv.tmp")).unwrap();
    let o = out.display().to_string();
    fails_with(
        &[
            "run",
            "--model",
            "assets/demo/model",
            "--graph",
            "assets/demo/graph",
            "--no-certify",
            "--plots",
            "0",
            "--out",
            &o,
        ],
        &["episode_0.csv"],
    );
    assert!(!out.join("episode_0.csv").exists());
}

/// `sera bench faults`: one row per condition; its healthy condition is Table 1's sera on
/// the same seeds, episode for episode (the scenarios drawn once, then only the sensors
/// change), and the faulty conditions run the same scenarios.
#[test]
fn the_fault_campaign_runs_table1s_scenarios_under_every_condition() {
    let out = temp_dir("faults");
    let t1 = temp_dir("faults-t1");
    let common = [
        "--trials",
        "1",
        "--seed",
        "1000",
        "--behaviours",
        "scripted,random",
        "--methods",
        "sera",
        "--threads",
        "2",
    ];
    let o = sera(
        &[
            &["bench", "faults", "--out", &out.display().to_string()][..],
            &DEMO_MODELS[..],
            &common[..],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("| dropout 30% | sera |"),
        "{}",
        stdout(&o)
    );
    let o = sera(
        &[
            &["bench", "table1", "--out", &t1.display().to_string()][..],
            &DEMO_MODELS[..],
            &common[..],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let f: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("faults.json")).unwrap()).unwrap();
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(t1.join("table1.json")).unwrap()).unwrap();
    let rows = f["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    let eps = f["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 6 * 4);
    let healthy: Vec<&serde_json::Value> = eps
        .iter()
        .filter(|e| e[0]["kind"] == "none")
        .map(|e| &e[1])
        .collect();
    let table: Vec<&serde_json::Value> = t["episodes"].as_array().unwrap().iter().collect();
    assert_eq!(healthy.len(), table.len());
    for (a, b) in healthy.iter().zip(&table) {
        for k in [
            "seed",
            "mode",
            "behaviour",
            "outcome",
            "execution_s",
            "min_clearance_m",
            "certified",
            "replans",
        ] {
            assert_eq!(a[k], b[k], "{k}");
        }
    }
    for row in rows {
        let seeds: Vec<&serde_json::Value> = eps
            .iter()
            .filter(|e| e[0] == row["condition"])
            .map(|e| &e[1]["seed"])
            .collect();
        assert_eq!(
            seeds,
            healthy.iter().map(|e| &e["seed"]).collect::<Vec<_>>(),
            "{}",
            row["name"]
        );
    }
}

/// Issue 15 (checked sizes): sizes that no machine can hold — a roadmap of 10^12 samples or
/// neighbours (an allocation abort before), MPNet demonstrations whose seeds pass u64::MAX
/// (an empty range), a latent map of 10^10 × 10^10 points — are refused with the flag, the
/// value and the allowed range (exit 2), before anything is allocated.
#[test]
fn sizes_past_what_fits_are_refused_not_aborted() {
    let model = "assets/demo/model";
    let out = temp_dir("sizes").display().to_string();
    fails_with(
        &[
            "build-graph",
            "--model",
            model,
            "--samples",
            "1000000000000",
            "--out",
            &out,
        ],
        &["samples = 1000000000000", "at most 10000000"],
    );
    fails_with(
        &[
            "build-graph",
            "--model",
            model,
            "--k",
            "100000000000",
            "--out",
            &out,
        ],
        &["k = 100000000000", "at most 1000"],
    );
    fails_with(
        &[
            "build-graph",
            "--model",
            model,
            "--decoded",
            "100000000000",
            "--out",
            &out,
        ],
        &["--decoded 100000000000", "at most"],
    );
    fails_with(
        &[
            "train-mpnet",
            "--seed",
            "18446744073709551615",
            "--demos",
            "50",
            "--out",
            &out,
        ],
        &["--demos 50", "fit in a u64"],
    );
    fails_with(
        &[
            "train-mpnet",
            "--demos",
            "50",
            "--epochs",
            "0",
            "--out",
            &out,
        ],
        &["--epochs 0"],
    );
    fails_with(
        &[
            "evaluate-vae",
            "--model",
            model,
            "--data",
            &out,
            "--grid",
            "10000000000",
        ],
        &["--grid 10000000000", "1 to 4096"],
    );
}

#[test]
fn scene_acm_writes_a_matrix_the_scene_file_loads() {
    let dir = temp_dir("acm");
    let out = dir.join("ur5.acm.toml");
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/dual_ur5.toml");
    let o = sera(&[
        "scene",
        "acm",
        "--scene",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--samples",
        "400",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let report: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(report["samples"], 400);
    assert_eq!(report["disabled"]["adjacent"], 12);
    let file = sera_scene::AcmFile::read(&out).unwrap();
    assert_eq!(file.samples, 400);
    assert!(file.pairs.len() >= 12);
    // A scene file naming it loads, with fewer pairs checked than without.
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/robots/ur5/ur5.urdf");
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("../robots/ur5/ur5.urdf", urdf.to_str().unwrap())
        .replace("dual_ur5.acm.toml", "ur5.acm.toml");
    let path = write(&dir, "scene.toml", &text);
    let with = sera_scene::Scene::load(&path).unwrap();
    let without = sera_scene::Scene::load_without_acm(&path).unwrap();
    assert!(with.pairs.len() < without.pairs.len());
    fails_with(
        &[
            "scene",
            "acm",
            "--scene",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--samples",
            "0",
        ],
        &["samples", "0"],
    );
}

#[test]
fn demo_on_another_scene_needs_from_scratch_and_bad_starts_are_named() {
    let scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/dual_ur5.toml");
    let dir = temp_dir("demo-scene");
    fails_with(
        &[
            "demo",
            "--scene",
            scene.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ],
        &["--from-scratch", "dual_ur5.toml"],
    );
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace(
            "start = [-1.2, -1.57, 1.2, -1.57, -1.57, 0.0]",
            "start = [-1.2, -1.57, 1.2]",
        )
        .replace(
            "../robots/ur5/ur5.urdf",
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("assets/robots/ur5/ur5.urdf")
                .to_str()
                .unwrap(),
        )
        .replace("acm = \"dual_ur5.acm.toml\"", "");
    let path = write(&dir, "bad_start.toml", &text);
    fails_with(
        &[
            "check",
            "--scene",
            &path,
            "--q1",
            "0,0,0,0,0,0",
            "--q2",
            "0,0,0,0,0,0",
        ],
        &["arm[0].start", "3"],
    );
}

/// `sera bench perception`: the estimator beside a method scored against the truth — a JSON
/// summary whose shares are shares and whose counts agree with the CSV of every update.
#[test]
fn bench_perception_scores_the_estimate_and_writes_its_updates() {
    let d = temp_dir("perception");
    let csv = d.join("updates.csv");
    let o = sera(
        &[
            &["bench", "perception"][..],
            &DEMO_MODELS[..],
            &[
                "--trials",
                "1",
                "--behaviours",
                "random",
                "--particles",
                "60",
                "--threads",
                "2",
                "--csv",
                csv.to_str().unwrap(),
            ],
        ]
        .concat(),
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(b["episodes"], 2);
    let share = b["containment_near"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&share), "{share}");
    let updates = b["updates"].as_u64().unwrap();
    // Readings every 50 ms: an episode of several seconds gives dozens of updates.
    assert!(updates > 20, "{updates}");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.starts_with("episode,seed,mode,behaviour,t_s,clearance_m,heard,contained"));
    assert!(header.contains("end_link_error_m"), "{header}");
    // The stand-in's share of near updates, from the CSV's rows, is the summary's.
    let cols: Vec<&str> = header.split(',').collect();
    let col = |name: &str| cols.iter().position(|c| *c == name).unwrap();
    let (clearance, stood, guarded) = (col("clearance_m"), col("stood_in"), col("guarded"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len() as u64, updates);
    let near: Vec<&Vec<&str>> = rows
        .iter()
        .filter(|r| r[clearance].parse::<f64>().unwrap() <= 0.5)
        .collect();
    let stood_in = near.iter().filter(|r| r[stood] == "true").count();
    let guard = near.iter().filter(|r| r[guarded] == "true").count();
    // The estimate stands in or guards, never both.
    assert!(!rows
        .iter()
        .any(|r| r[stood] == "true" && r[guarded] == "true"));
    assert_eq!(near.len() as u64, b["near_updates"].as_u64().unwrap());
    if !near.is_empty() {
        let share = b["stand_in_share_near"].as_f64().unwrap();
        assert!(
            (share - stood_in as f64 / near.len() as f64).abs() < 1e-9,
            "{share}"
        );
        let share = b["guard_share_near"].as_f64().unwrap();
        assert!(
            (share - guard as f64 / near.len() as f64).abs() < 1e-9,
            "{share}"
        );
    }
}

#[test]
fn bench_perception_without_particles_names_the_flag() {
    fails_with(
        &[
            "bench",
            "perception",
            "--model",
            "assets/demo/model",
            "--graph",
            "assets/demo/graph",
            "--particles",
            "0",
        ],
        &["--particles", "0"],
    );
}

/// `--with estimate`: the estimate of arm_1 runs in sera's controller on the readings (its
/// counters in the episode's stats: updates, and of them the ones after which it stood for
/// arm_1), the trace carries what arm_2 believed while it did, and the replay draws exactly
/// those frames.
#[test]
fn run_with_the_estimate_counts_it_and_the_replay_draws_it() {
    let d = temp_dir("with-estimate");
    let o = d.display().to_string();
    let r = sera(
        &[
            &["run"][..],
            &DEMO_MODELS[..],
            &[
                "--mode",
                "b",
                "--behaviour",
                "scripted",
                "--seed",
                "3",
                "--with",
                "estimate",
                "--plots",
                "0",
                "--out",
                &o,
            ],
        ]
        .concat(),
    );
    assert!(r.status.success(), "{}", stderr(&r));
    let ep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("episode_3.json")).unwrap()).unwrap();
    let stats = &ep["result"]["stats"];
    let updates = stats["estimate_updates"].as_u64().unwrap_or(0);
    let used = stats["estimate_used"].as_u64().unwrap_or(0);
    assert!(updates > 20, "{stats}");
    assert!(used > 0 && used <= updates, "{stats}");
    let believed_rows = ep["result"]["trace"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|row| row["telemetry"]["arm1_estimate"].is_array())
        .count();
    assert!(believed_rows > 0);
    let page = d.join("replay.html");
    let r = sera(&[
        "replay",
        "--episode",
        d.join("episode_3.json").to_str().unwrap(),
        "--out",
        page.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    let html = std::fs::read_to_string(&page).unwrap();
    let start = html.find("id=\"replay-data\">").unwrap() + "id=\"replay-data\">".len();
    let end = start + html[start..].find("</script>").unwrap();
    let data: serde_json::Value =
        serde_json::from_str(&html[start..end].replace("<\\/", "</")).unwrap();
    let drawn = data[0]["frames"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["believed"].as_array().is_some_and(|b| !b.is_empty()))
        .count();
    assert_eq!(drawn, believed_rows);
}
