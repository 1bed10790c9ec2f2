//! `sera place-sensors` as a step: a dataset in, a sensors file (the paper's sites and the
//! greedy cover, compared on held-out collision events) and its figures out.

use std::path::{Path, PathBuf};

use sera_sensors::placement::PlacementSettings;
use sera_sensors::SensorsFile;

use crate::error::{create_dir, Ctx, PipelineError, Result};
use crate::progress::{counter, Progress};

/// What to place from, and where the results go.
#[derive(Debug, Clone)]
pub struct PlaceRequest {
    /// The dataset directory.
    pub data: PathBuf,
    /// The sensors file to write; the figures go beside it ([`plots_dir`]).
    pub out: PathBuf,
    /// Coverage target, sensor budget, detection range, candidate grid.
    pub settings: PlacementSettings,
    /// At most this many training collision events (evenly spread; 0 = all); a quarter as
    /// many held-out ones.
    pub max_events: usize,
    /// Draw the figures.
    pub plots: bool,
}

/// What [`place_sensors`] wrote.
#[derive(Debug)]
pub struct Placed {
    /// The sensors file's content.
    pub file: SensorsFile,
    /// Where it is.
    pub out: PathBuf,
    /// The figures written and their directory.
    pub plots: Option<(usize, PathBuf)>,
}

fn thin<T: Clone>(v: &[T], max: usize) -> Vec<T> {
    if max == 0 || v.len() <= max {
        return v.to_vec();
    }
    (0..max).map(|i| v[i * v.len() / max].clone()).collect()
}

/// `sensors.json` → `sensors_plots/`.
pub fn plots_dir(out: &Path) -> PathBuf {
    let stem = out
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("sensors");
    out.with_file_name(format!("{stem}_plots"))
}

/// Places arm_2's sensors from the collision events of `req.data`.
///
/// # Errors
/// The dataset, too few collision events, or the outputs.
pub fn place_sensors(req: &PlaceRequest, progress: &dyn Progress) -> Result<Placed> {
    req.settings.validate()?;
    let d = crate::dataset::read(&req.data)?;
    let ev = sera_dataset::collision_events(&d.scene, &d.table, &req.settings)
        .ctx(|| format!("dataset {}", req.data.display()))?;
    let (train, test) = (
        thin(&ev.train, req.max_events),
        thin(&ev.test, req.max_events / 4),
    );
    if train.is_empty() || test.is_empty() {
        return Err(PipelineError::Invalid(format!(
            "the dataset has too few collision events ({} training, {} held-out): generate more samples",
            train.len(),
            test.len()
        )));
    }
    progress.note(&format!(
        "{} training and {} held-out collision events, {} training contacts",
        train.len(),
        test.len(),
        ev.train_contacts.len()
    ));
    progress.note("scoring candidate sites and the paper's sites …");
    let on = counter(progress, "events scored");
    let mut placed = sera_sensors::place(
        &d.scene,
        sera_scene::ADAPTIVE,
        &ev.train_contacts,
        &train,
        &test,
        &req.settings,
        &|done, total| on(done as u64, total as u64),
    );
    placed.file.data = req.data.display().to_string();
    placed.file.write(&req.out)?;
    let plots = if req.plots {
        let dir = plots_dir(&req.out);
        create_dir(&dir)?;
        let files = sera_plot::placement::placement(
            &d.scene,
            &dir,
            &placed.file,
            &placed.tagged,
            &placed.paper,
            &placed.chosen,
        )?;
        Some((files, dir))
    } else {
        None
    };
    Ok(Placed {
        file: placed.file,
        out: req.out.clone(),
        plots,
    })
}

impl std::fmt::Display for Placed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "sensors: {}", self.out.display())?;
        if let Some((files, dir)) = &self.plots {
            writeln!(f, "plots: {files} files in {}", dir.display())?;
        }
        let r = &self.file;
        write!(
            f,
            "collision events: {} training, {} held-out",
            r.events[0], r.events[1]
        )?;
        for m in &r.methods {
            let last = |v: &[f64]| v.last().copied().unwrap_or(0.0) * 100.0;
            let curve: Vec<String> = m
                .test_curve
                .iter()
                .map(|v| format!("{:.0}", v * 100.0))
                .collect();
            write!(
                f,
                "\n{:<48} {:>2} sensors: detects {:5.1}% of training, {:5.1}% of held-out events\n  held-out coverage after 1..n sensors (%): {}",
                m.method,
                m.sensors.len(),
                last(&m.train_curve),
                last(&m.test_curve),
                curve.join(" ")
            )?;
        }
        Ok(())
    }
}
