//! An episode's files, as `sera run --out` writes them: `episode_SEED.json` (what the seed
//! decides: scenario, trace, paths, outcome — two runs give the same bytes),
//! `episode_SEED.timing.json` (what the wall clock measured) and `episode_SEED.csv` (the
//! trace, one row per logged instant, for pandas).

use std::fmt::Write as _;
use std::path::Path;

use sera_scene::Scene;
use sera_sim::{EpisodeResult, Scenario};
use serde_json::{Map, Value};

use crate::runner::Episode;
use crate::BenchError;

/// The wall-clock fields of an episode's `result` and `record`: compute time and the total
/// runtime that includes it, replanning latencies. (`cycles` keeps only its count, `stats`
/// loses [`WALL_CLOCK_STATS`].)
pub const WALL_CLOCK_FIELDS: [&str; 4] = ["compute_s", "total_s", "t_total_s", "replan_us"];

/// The wall-clock fields of the controller's `stats`.
pub const WALL_CLOCK_STATS: [&str; 3] = ["plan_ns", "replan_ns", "estimate_ns"];

/// Moves what the wall clock measured out of an episode file's JSON (`{"scenario",
/// "result", "record"}`) and returns it in the same shape ([`WALL_CLOCK_FIELDS`],
/// [`WALL_CLOCK_STATS`], the control-cycle times but their count). What stays is what the
/// seed decides.
pub fn split_wall_clock(episode: &mut Value) -> Value {
    let mut timing = Map::new();
    for part in ["result", "record"] {
        let Some(o) = episode.get_mut(part).and_then(|v| v.as_object_mut()) else {
            continue;
        };
        let mut t = Map::new();
        for k in WALL_CLOCK_FIELDS {
            if let Some(v) = o.remove(k) {
                t.insert(k.into(), v);
            }
        }
        if let Some(c) = o.get_mut("cycles").and_then(|v| v.as_object_mut()) {
            let times: Map<String, Value> = c
                .iter()
                .filter(|(k, _)| k.as_str() != "cycles")
                .map(|(k, v)| (k.clone(), v.clone()))
                .collect();
            c.retain(|k, _| k == "cycles");
            t.insert("cycles".into(), Value::Object(times));
        }
        if let Some(st) = o.get_mut("stats").and_then(|v| v.as_object_mut()) {
            let mut times = Map::new();
            for k in WALL_CLOCK_STATS {
                if let Some(v) = st.remove(k) {
                    times.insert(k.into(), v);
                }
            }
            t.insert("stats".into(), Value::Object(times));
        }
        timing.insert(part.into(), Value::Object(t));
    }
    Value::Object(timing)
}

/// The trace as CSV: time, both arms' joints (`{arm}_{joint}` columns, the dataset's
/// names), clearance and the controller's telemetry.
pub fn trace_csv(scene: &Scene, r: &EpisodeResult) -> String {
    let mut s = String::from("t_s");
    for a in &scene.arms {
        for j in a.robot.dof_names() {
            let _ = write!(s, ",{}_{j}", a.name);
        }
    }
    s.push_str(",clearance_m,sensed_distance_m,safety_m,speed_scale,stopped,evading,echoes,obstacles,replans,target\n");
    for row in &r.trace {
        let _ = write!(s, "{}", row.t);
        for v in row.q1.iter().chain(&row.q2) {
            let _ = write!(s, ",{v}");
        }
        let tl = &row.telemetry;
        let sensed = if tl.sensed_distance_m.is_finite() {
            tl.sensed_distance_m.to_string()
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            ",{},{sensed},{},{},{},{},{},{},{},{}",
            row.clearance_m,
            tl.safety_m,
            tl.speed_scale,
            u8::from(tl.stopped),
            u8::from(tl.evading),
            row.echoes,
            row.obstacles,
            row.replans,
            row.target
        );
    }
    s
}

/// Writes the episode's three files into `dir`.
///
/// # Errors
/// [`BenchError::File`] naming a file that cannot be written.
pub fn write_episode(
    dir: &Path,
    scene: &Scene,
    sc: &Scenario,
    r: &EpisodeResult,
    e: &Episode,
) -> Result<(), BenchError> {
    let seed = sc.seed;
    let mut episode = serde_json::json!({"scenario": sc, "result": r, "record": e});
    let timing = split_wall_clock(&mut episode);
    // Each file whole or not at all: written beside its name, then renamed over it.
    let write =
        |name: String, text: String| crate::table::write_atomic(&dir.join(name), text.as_bytes());
    let json = |v: &Value| serde_json::to_string(v).unwrap_or_default();
    write(format!("episode_{seed}.json"), json(&episode))?;
    write(format!("episode_{seed}.timing.json"), json(&timing))?;
    write(format!("episode_{seed}.csv"), trace_csv(scene, r))
}
