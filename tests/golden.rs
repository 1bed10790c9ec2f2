//! Golden episodes: for fixed seeds, what every deterministic method does — its whole
//! episode file (scenario, trace, paths, outcome; the wall-clock measurements are in the
//! timing file beside it) — is, byte for byte, what `tests/golden/episodes.txt` recorded.
//! A refactor that is meant to change nothing must leave these digests alone; a change of
//! behaviour is re-recorded on purpose with `SERA_BLESS=1 cargo test --release --test
//! golden` and shows in the diff.
//!
//! MPNet is left out: its networks run on `gemm`, whose kernels are chosen by the CPU's
//! features at run time, so its last bits may differ from one machine to another.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

/// (method, roadmap, mode, arm_1 behaviour, seed).
const CASES: &[(&str, &str, &str, &str, u64)] = &[
    ("sera", "graph-6d", "a", "random", 1000),
    ("sera", "graph-6d", "b", "scripted", 1001),
    ("sera", "graph-6d", "b", "adversarial", 1002),
    ("sera", "graph", "b", "scripted", 1001),
    ("sera-paper", "graph", "b", "scripted", 1001),
    ("sera-joint", "graph", "b", "random", 1003),
    ("drrt", "graph", "a", "scripted", 1004),
    ("omniscient", "graph", "b", "scripted", 1001),
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn golden_file() -> PathBuf {
    root().join("tests/golden/episodes.txt")
}

/// FNV-1a, 64 bits: a digest needs no cryptography here, only to change with the bytes.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Takes the wall-clock measurements out of an episode file (compute time, replanning
/// latencies, control-cycle times; the count of cycles stays).
fn strip_wall_clock(v: &mut Value) {
    for part in ["record", "result"] {
        let Some(o) = v.get_mut(part).and_then(Value::as_object_mut) else {
            continue;
        };
        for k in sera::bench::record::WALL_CLOCK_FIELDS {
            o.remove(k);
        }
        if let Some(c) = o.get_mut("cycles").and_then(Value::as_object_mut) {
            c.retain(|k, _| k == "cycles");
        }
        if let Some(s) = o.get_mut("stats").and_then(Value::as_object_mut) {
            for k in sera::bench::record::WALL_CLOCK_STATS {
                s.remove(k);
            }
        }
    }
}

/// Runs one case and returns its line: case, digest, outcome, targets reached.
fn run_case(
    out: &Path,
    (method, graph, mode, behaviour, seed): (&str, &str, &str, &str, u64),
) -> String {
    let dir = out.join(format!("{method}-{graph}-{mode}-{behaviour}-{seed}"));
    let r = Command::new(env!("CARGO_BIN_EXE_sera"))
        .current_dir(root())
        .args([
            "run",
            "--model",
            "assets/demo/model",
            "--graph",
            &format!("assets/demo/{graph}"),
            "--method",
            method,
            "--mode",
            mode,
            "--behaviour",
            behaviour,
            "--threads",
            "1",
            "--plots",
            "0",
        ])
        // Certifying costs ~10 s a scenario; the omniscient method plays the certificate, so
        // its case covers certification.
        .args(if method == "omniscient" {
            &[][..]
        } else {
            &["--no-certify"][..]
        })
        .args(["--seed", &seed.to_string(), "--out"])
        .arg(&dir)
        .output()
        .expect("run sera");
    assert!(
        r.status.success(),
        "{method} {mode} {behaviour} {seed}: {}",
        String::from_utf8_lossy(&r.stderr)
    );
    let text = std::fs::read_to_string(dir.join(format!("episode_{seed}.json"))).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    // The episode file holds nothing the wall clock measured (that is in its timing file).
    let mut stripped = v.clone();
    strip_wall_clock(&mut stripped);
    assert_eq!(
        stripped, v,
        "{method} {seed}: wall-clock fields in the episode file"
    );
    let timing: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join(format!("episode_{seed}.timing.json"))).unwrap(),
    )
    .unwrap();
    assert!(timing["result"]["compute_s"].is_number(), "{timing}");
    let bytes = text.as_bytes();
    let outcome = v["record"]["outcome"].as_str().unwrap_or("?").to_string();
    let reached = &v["record"]["targets_reached"];
    format!(
        "{method} {graph} {mode} {behaviour} {seed} {:016x} {outcome} {reached}",
        fnv1a(bytes)
    )
}

#[test]
fn deterministic_methods_repeat_their_recorded_episodes() {
    let out = std::env::temp_dir().join(format!("sera-golden-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let lines: Vec<String> = CASES.iter().map(|&c| run_case(&out, c)).collect();
    // The same case twice gives the same bytes (what the golden file relies on).
    assert_eq!(run_case(&out.join("again"), CASES[1]), lines[1]);
    let _ = std::fs::remove_dir_all(&out);
    let now = lines.join("\n") + "\n";
    if std::env::var_os("SERA_BLESS").is_some() {
        std::fs::create_dir_all(golden_file().parent().unwrap()).unwrap();
        std::fs::write(golden_file(), &now).unwrap();
        return;
    }
    let recorded = std::fs::read_to_string(golden_file())
        .expect("tests/golden/episodes.txt (record it with SERA_BLESS=1)");
    let differ: Vec<String> = recorded
        .lines()
        .zip(now.lines())
        .filter(|(a, b)| a != b)
        .map(|(a, b)| format!("recorded {a}\n     now {b}"))
        .collect();
    assert!(
        differ.is_empty() && recorded.lines().count() == now.lines().count(),
        "episodes changed (re-record on purpose with SERA_BLESS=1):\n{}",
        differ.join("\n")
    );
}

#[test]
fn the_digest_sees_every_byte_and_only_wall_clock_fields_are_stripped() {
    assert_ne!(fnv1a(b"ab"), fnv1a(b"ba"));
    assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    let mut v = serde_json::json!({
        "record": {"compute_s": 1.0, "outcome": "success", "cycles": {"cycles": 3, "max_us": 9.0}},
        "result": {"total_s": 2.0, "stats": {"plan_ns": 5, "replans": 1}},
    });
    strip_wall_clock(&mut v);
    assert_eq!(
        v,
        serde_json::json!({
            "record": {"outcome": "success", "cycles": {"cycles": 3}},
            "result": {"stats": {"replans": 1}},
        })
    );
}

/// Keys whose values the seed does not decide, wherever they sit in a JSON file the demo
/// writes: what the wall clock measured (stage and build times, compute time and the total
/// runtime that includes it and what is derived from it, replanning latencies,
/// control-cycle times), the machine (its threads) and the invocation (the command line,
/// whose first word is the path of the binary).
const NOT_SEEDED_KEYS: &[&str] = &[
    "command",
    "threads",
    "s",
    "elapsed_s",
    "build_s",
    "wall_s",
    "machine",
    "compute_s",
    "compute_s_mean_success",
    "t_total_s",
    "t_total_s_mean_success",
    "total_s",
    "total_s_mean_success",
    "replan_latency_us_p50",
    "replan_latency_us_p99",
    "t_over_t_star",
    "beats_t_star",
    "replan_us",
    "replan_us_p50",
    "replan_us_p99",
    "cycles",
    "cycle_max_us_p50",
    "cycle_max_us",
    "cycle_p99_us_p99",
    "cycles_over_1ms",
    "cycle_cpu_max_us",
    "cycles_over_1ms_cpu",
    "plan_ns",
    "replan_ns",
];

/// A demo JSON file as the seed decides it: [`NOT_SEEDED_KEYS`] removed, the output directory
/// written as `<out>`, and MPNet's cells and episodes left out (see the module doc).
fn seed_decided(v: &mut Value, out: &str) {
    match v {
        Value::Object(o) => {
            o.retain(|k, _| !NOT_SEEDED_KEYS.contains(&k.as_str()));
            o.values_mut().for_each(|x| seed_decided(x, out));
        }
        Value::Array(a) => {
            a.retain(|x| x.get("method").and_then(Value::as_str) != Some("mpnet"));
            a.iter_mut().for_each(|x| seed_decided(x, out));
        }
        Value::String(s) if s.contains(out) => *s = s.replace(out, "<out>"),
        _ => {}
    }
}

/// Every file under `dir`, as paths relative to it, sorted.
fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut all = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                all.push(p.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    all.sort();
    all
}

#[test]
fn the_demo_repeats_its_recorded_files() {
    let out = std::env::temp_dir().join(format!("sera-golden-demo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let r = Command::new(env!("CARGO_BIN_EXE_sera"))
        .current_dir(root())
        .args(["demo", "--episodes", "1", "--trials", "1", "--out"])
        .arg(&out)
        .output()
        .expect("run sera demo");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let out_s = out.display().to_string();
    let mut lines = Vec::new();
    for rel in files_under(&out) {
        let name = rel.display().to_string();
        // Wall-clock through and through: timing files, the report page, the Markdown
        // table and the runtime charts (T includes compute time).
        let skip = name.ends_with(".timing.json")
            || name.ends_with(".html")
            || name.ends_with(".md")
            || name == "table1/t.png"
            || name == "table1/t_star.png";
        if skip {
            continue;
        }
        let bytes = std::fs::read(out.join(&rel)).unwrap();
        let digest = if name.ends_with(".json") {
            let mut v: Value = serde_json::from_slice(&bytes).unwrap();
            seed_decided(&mut v, &out_s);
            fnv1a(serde_json::to_string(&v).unwrap().as_bytes())
        } else {
            fnv1a(&bytes)
        };
        lines.push(format!("{name} {digest:016x}"));
    }
    let _ = std::fs::remove_dir_all(&out);
    let now = lines.join("\n") + "\n";
    let golden = root().join("tests/golden/demo.txt");
    if std::env::var_os("SERA_BLESS").is_some() {
        std::fs::write(&golden, &now).unwrap();
        return;
    }
    let recorded = std::fs::read_to_string(&golden)
        .expect("tests/golden/demo.txt (record it with SERA_BLESS=1)");
    let rec: std::collections::BTreeMap<&str, &str> =
        recorded.lines().filter_map(|l| l.split_once(' ')).collect();
    let cur: std::collections::BTreeMap<&str, &str> =
        now.lines().filter_map(|l| l.split_once(' ')).collect();
    let differ: Vec<String> = rec
        .keys()
        .chain(cur.keys())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .filter(|k| rec.get(*k) != cur.get(*k))
        .map(|k| format!("{k}: recorded {:?}, now {:?}", rec.get(k), cur.get(k)))
        .collect();
    assert!(
        differ.is_empty(),
        "demo files changed (re-record on purpose with SERA_BLESS=1):\n{}",
        differ.join("\n")
    );
}

#[test]
fn seed_decided_drops_wall_clock_keys_mpnet_and_the_output_directory() {
    let mut v = serde_json::json!({
        "wall_s": 3.0, "model": "/tmp/x/model",
        "cells": [{"method": "mpnet", "success": 1}, {"method": "sera", "success": 2, "compute_s": 0.1}],
    });
    seed_decided(&mut v, "/tmp/x");
    assert_eq!(
        v,
        serde_json::json!({"model": "<out>/model", "cells": [{"method": "sera", "success": 2}]})
    );
}
