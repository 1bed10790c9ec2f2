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
        for k in ["compute_s", "t_total_s", "total_s", "replan_us"] {
            o.remove(k);
        }
        if let Some(c) = o.get_mut("cycles").and_then(Value::as_object_mut) {
            c.retain(|k, _| k == "cycles");
        }
        if let Some(s) = o.get_mut("stats").and_then(Value::as_object_mut) {
            s.remove("plan_ns");
            s.remove("replan_ns");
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
