//! sera's controller on the paper's 2-D latent roadmap (`assets/demo/graph`), on its 42
//! sensors, against a scripted arm_1 that parks beside arm_2's target. The roadmap nodes
//! nearest the target that reach it straight (the goal's entries) can all lie where the
//! parked arm_1 stands; a search toward them finds no way at all, and before the entries
//! were widened the arm stayed in `planning` for the whole episode (two of these three
//! seeds timed out without a plan).

use std::process::Command;

use serde_json::Value;

#[test]
fn on_the_latent_roadmap_a_target_beside_a_parked_arm_1_is_reached() {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = std::env::temp_dir().join(format!("sera-latent-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_sera"))
        .current_dir(root)
        .args([
            "run",
            "--model",
            "assets/demo/model",
            "--graph",
            "assets/demo/graph",
            "--mode",
            "a",
            "--behaviour",
            "scripted",
            "--seed",
            "1000",
            "--episodes",
            "3",
            "--plots",
            "0",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("sera runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for seed in 1000..1003 {
        let path = out.join(format!("episode_{seed}.json"));
        let text = std::fs::read_to_string(&path).expect("the episode file");
        let ep: Value = serde_json::from_str(&text).expect("episode JSON");
        let r = &ep["result"];
        let states: Vec<&str> = r["states"]
            .as_array()
            .expect("the state machine's transitions")
            .iter()
            .filter_map(|s| s[1].as_str())
            .collect();
        assert_eq!(
            r["outcome"], "success",
            "seed {seed}: {} (states {states:?})",
            r["outcome"]
        );
        assert!(
            states
                .iter()
                .any(|s| *s == "following" || *s == "detouring"),
            "seed {seed}: never followed a plan ({states:?})"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
