//! Parsing user input from the command line, with messages that name the flag and value.

use anyhow::{bail, Context, Result};
use sera_scene::Scene;

/// Parses `"0.1,0.2,-0.3"`; every element must be a number (NaN and inf are parsed and
/// then rejected by the joint checks, which name the joint).
pub fn parse_list(flag: &str, text: &str) -> Result<Vec<f64>> {
    if text.trim().is_empty() {
        bail!("{flag}: empty list");
    }
    text.split(',')
        .enumerate()
        .map(|(i, t)| {
            t.trim().parse::<f64>().with_context(|| {
                format!("{flag}: element {} '{}' is not a number", i + 1, t.trim())
            })
        })
        .collect()
}

/// Parses exactly three numbers.
pub fn parse3(flag: &str, text: &str) -> Result<[f64; 3]> {
    let v = parse_list(flag, text)?;
    if v.len() != 3 {
        bail!(
            "{flag}: expected 3 comma-separated numbers, got {}",
            v.len()
        );
    }
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        bail!("{flag}: {bad} is not a finite number");
    }
    Ok([v[0], v[1], v[2]])
}

/// Writes JSON to stdout (pretty).
pub fn print_json<T: serde::Serialize>(value: &T) -> Result<()> {
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut out, value)?;
    writeln!(out)?;
    Ok(())
}

/// A quaternion as `[x, y, z, w]` with `w ≥ 0` (the convention of `fk_reference.json`).
pub fn xyzw(q: &nalgebra::UnitQuaternion<f64>) -> [f64; 4] {
    let c = q.coords;
    let s = if c.w < 0.0 { -1.0 } else { 1.0 };
    [s * c.x, s * c.y, s * c.z, s * c.w]
}

/// The scene a model (in `dir`) was trained on: [`sera_bench::load::model_scene`].
pub fn scene_of(card: &sera_vae::ModelCard, dir: &std::path::Path) -> Result<Scene> {
    Ok(sera_bench::load::model_scene(card, dir)?)
}
