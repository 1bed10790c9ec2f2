//! With the cargo feature `rerun`: `sera replay --rrd` writes an episode as a Rerun
//! recording (`cargo test --release --features rerun --test rerun`). Without the feature the
//! flag is a clear error.

use std::process::Command;

fn sera(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sera"))
        .args(args)
        .output()
        .expect("run sera")
}

#[test]
fn replay_writes_a_rerun_recording_when_built_with_the_feature() {
    let dir = std::env::temp_dir().join(format!("sera-rerun-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let root = env!("CARGO_MANIFEST_DIR");
    let (model, graph) = (
        format!("{root}/assets/demo/model"),
        format!("{root}/assets/demo/graph"),
    );
    let runs = dir.join("runs").display().to_string();
    let o = sera(&[
        "run",
        "--model",
        &model,
        "--graph",
        &graph,
        "--episodes",
        "1",
        "--plots",
        "0",
        "--out",
        &runs,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let episode = dir.join("runs/episode_0.json").display().to_string();
    let rrd = dir.join("episode.rrd");
    let o = sera(&[
        "replay",
        "--episode",
        &episode,
        "--out",
        &dir.join("replay.html").display().to_string(),
        "--rrd",
        &rrd.display().to_string(),
    ]);
    if cfg!(feature = "rerun") {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let bytes = std::fs::read(&rrd).unwrap();
        // An RRD stream starts with its magic; every logged instant adds data.
        assert_eq!(&bytes[..4], b"RRF2");
        assert!(bytes.len() > 20_000, "{} bytes", bytes.len());
    } else {
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("--features rerun"));
    }
    assert!(dir.join("replay.html").exists() || !cfg!(feature = "rerun"));
}
