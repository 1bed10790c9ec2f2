//! What the closed-loop scenario tests share: `sera run` on the shipped demo model.

use std::process::Command;

use serde_json::Value;

/// Runs `sera run --model assets/demo/model --graph assets/demo/graph ARGS --plots 0` from
/// the repository's root into a fresh temporary directory (named after `tag`), and returns
/// the episode file (JSON) of each of `seeds`; the directory is removed.
pub fn episodes(tag: &str, args: &[&str], seeds: &[u64]) -> Vec<Value> {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::env::temp_dir().join(format!("sera-{tag}-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_sera"))
        .current_dir(root)
        .args([
            "run",
            "--model",
            "assets/demo/model",
            "--graph",
            "assets/demo/graph",
        ])
        .args(args)
        .args(["--plots", "0", "--out"])
        .arg(&out)
        .output()
        .expect("sera runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let eps = seeds
        .iter()
        .map(|seed| {
            let path = out.join(format!("episode_{seed}.json"));
            let text = std::fs::read_to_string(&path).expect("the episode file");
            serde_json::from_str(&text).expect("episode JSON")
        })
        .collect();
    let _ = std::fs::remove_dir_all(&out);
    eps
}
