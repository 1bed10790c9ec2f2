//! `sera demo` end to end: the default run (shipped models) writes every stage's files and
//! a report whose 3-D replay a real browser plays — headless Chromium opens the page, the
//! replay advances, and a screenshot shows both arms in their colours; `--from-scratch`
//! rebuilds small models with the command their cards record.

use std::path::{Path, PathBuf};
use std::process::Command;

fn sera(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sera"))
        .args(args)
        .output()
        .expect("run sera")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sera-demo-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// The Chromium to test with: `SERA_CHROMIUM`, else `/usr/bin/chromium`. Without one the
/// browser part is skipped — except under CI (`CI` set), where it must run.
fn chromium() -> Option<PathBuf> {
    let p = std::env::var_os("SERA_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    if p.exists() {
        return Some(p);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI needs Chromium for the report test ({} missing; .ci/run installs it)",
        p.display()
    );
    eprintln!("skipping the browser check: no Chromium at {}", p.display());
    None
}

fn browser(exe: &Path, profile: &Path, extra: &[&str], url: &str) -> std::process::Output {
    let mut c = Command::new(exe);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
    ])
    .arg(format!("--user-data-dir={}", profile.display()))
    .args(extra)
    .arg(url);
    c.output().expect("run chromium")
}

/// Pixels whose colour is `rgb` under some shading (same direction, bright enough).
fn count_colour(img: &[u8], channels: usize, rgb: [u8; 3]) -> usize {
    let c = rgb.map(f64::from);
    let cn = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    img.chunks(channels)
        .filter(|p| {
            let v = [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])];
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            n > 60.0 && (v[0] * c[0] + v[1] * c[1] + v[2] * c[2]) / (n * cn) > 0.995
        })
        .count()
}

#[test]
fn the_demo_writes_a_report_whose_replay_a_browser_plays() {
    let out = tmp("default");
    let o = sera(&[
        "demo",
        "--out",
        &out.display().to_string(),
        "--episodes",
        "1",
        "--trials",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The roadmaps built from the shipped models are the shipped roadmaps.
    assert_eq!(
        std::fs::read(out.join("graph/roadmap.safetensors")).unwrap(),
        include_bytes!("../assets/demo/graph/roadmap.safetensors")
    );
    assert_eq!(
        std::fs::read(out.join("graph-6d/roadmap.safetensors")).unwrap(),
        include_bytes!("../assets/demo/graph-6d/roadmap.safetensors")
    );
    let stages = json(&out.join("stages.json"));
    let names: Vec<&str> = stages["stages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["stage"].as_str().unwrap())
        .collect();
    for n in [
        "dataset",
        "sensor placement",
        "VAE evaluation",
        "latent roadmap",
        "sera's roadmap (6-D, decoded)",
        "closed-loop episodes",
        "Table 1 (small)",
        "report",
    ] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    for f in [
        "data/meta.json",
        "sensors/sensors.json",
        "model/latent.png",
        "graph/roadmap.safetensors",
        "runs/a-scripted/summary.json",
        "runs/b-adversarial/summary.json",
        "table1/table1.md",
        "report.html",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "the report must not need the network"
    );
    assert!(html.contains("id=\"replay-data\"") && html.contains("data:image/png;base64,"));
    assert!(html.contains("*paper:*") || html.contains("paper: SERA"));
    // Every stage's figures reach the page (issue 15: the dataset's row count was "null").
    let meta = json(&out.join("data/meta.json"));
    assert!(
        html.contains(&format!("{} rows in", meta["counts"]["rows"])),
        "the dataset section lacks the row count"
    );
    assert!(
        !html.contains("null rows") && !html.contains(">null "),
        "a stage's figure is missing from the report"
    );
    let Some(exe) = chromium() else { return };
    let url = format!("file://{}", out.join("report.html").display());
    let profile = out.join("chromium-profile");
    // The replay advances: played for 3 s of virtual time, the frame counter moved on.
    let dom = browser(
        &exe,
        &profile,
        &["--virtual-time-budget=3000", "--dump-dom"],
        &format!("{url}#play"),
    );
    let dom = String::from_utf8_lossy(&dom.stdout);
    let frame: usize = dom
        .split("<span id=\"frame\">")
        .nth(1)
        .and_then(|s| s.split('<').next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| {
            panic!(
                "no frame counter in the DOM:\n{}",
                &dom[..dom.len().min(2000)]
            )
        });
    assert!(frame >= 5, "the replay did not advance (frame {frame})");
    // A screenshot of instant 40 shows both arms in their colours.
    let shot = out.join("shot.png");
    let o = browser(
        &exe,
        &profile,
        &[
            "--window-size=1000,900",
            &format!("--screenshot={}", shot.display()),
        ],
        &format!("{url}#frame=40"),
    );
    assert!(
        shot.exists(),
        "no screenshot: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&shot).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let img = &buf[..info.buffer_size()];
    let arm1 = count_colour(img, channels, [230, 85, 13]);
    let arm2 = count_colour(img, channels, [49, 130, 189]);
    println!(
        "screenshot {}×{}: arm_1 {arm1} px, arm_2 {arm2} px",
        info.width, info.height
    );
    assert!(arm1 > 500 && arm2 > 500, "arm_1 {arm1} px, arm_2 {arm2} px");
}

#[test]
fn from_scratch_rebuilds_small_models_with_the_command_their_cards_record() {
    let out = tmp("scratch");
    let o = sera(&[
        "demo",
        "--from-scratch",
        "--out",
        &out.display().to_string(),
        "--samples",
        "20000",
        "--epochs",
        "1",
        "--mpnet-demos",
        "40",
        "--episodes",
        "1",
        "--trials",
        "1",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let vae = json(&out.join("model/config.json"));
    let cmd = vae["provenance"]["dataset"]["command"].to_string();
    assert!(
        cmd.contains("demo") && cmd.contains("--from-scratch"),
        "{cmd}"
    );
    let six = json(&out.join("model-6d/config.json"));
    assert_eq!(six["vae"]["latent"], 6);
    let cmd = six["provenance"]["dataset"]["command"].to_string();
    assert!(cmd.contains("--from-scratch"), "{cmd}");
    assert!(out.join("graph-6d/roadmap.safetensors").exists());
    let mp = json(&out.join("mpnet/mpnet.json"));
    let cmd = mp["provenance"]["command"].as_str().unwrap();
    assert!(
        cmd.contains("demo") && cmd.contains("--from-scratch"),
        "{cmd}"
    );
    assert!(out.join("report.html").exists());
    // The shipped models record the same kind of command (with their sizes and seed).
    let shipped: serde_json::Value =
        serde_json::from_str(include_str!("../assets/demo/model/config.json")).unwrap();
    let cmd = shipped["provenance"]["dataset"]["command"].to_string();
    assert!(
        cmd.contains("demo") && cmd.contains("--from-scratch"),
        "{cmd}"
    );
    let shipped: serde_json::Value =
        serde_json::from_str(include_str!("../assets/demo/mpnet/mpnet.json")).unwrap();
    let cmd = shipped["provenance"]["command"].as_str().unwrap();
    assert!(
        cmd.contains("demo") && cmd.contains("--from-scratch"),
        "{cmd}"
    );
}
