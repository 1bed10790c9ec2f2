//! `sera generate` and `sera dataset merge` as steps: a scene spec and a [`DatasetSpec`] in,
//! a dataset directory out; and a finished dataset read back as the rows the VAE trains on.

use std::path::Path;

use sera_dataset::run::{DatasetMeta, RunOptions};
use sera_dataset::DatasetSpec;
use sera_scene::Scene;

use crate::error::{Ctx, PipelineError, Result};
use crate::progress::{counter, Progress};

/// Generates the dataset of `spec` on the scene `opts.scene_spec` into `opts.out`, on
/// `threads` workers (all cores when `None`).
///
/// # Errors
/// The scene, the settings or the output directory.
pub fn generate(
    spec: &DatasetSpec,
    opts: &RunOptions,
    threads: Option<usize>,
    progress: &dyn Progress,
) -> Result<DatasetMeta> {
    let scene =
        Scene::load(&opts.scene_spec).ctx(|| format!("loading scene {}", opts.scene_spec))?;
    let pool = crate::pool(threads)?;
    let on = counter(progress, "samples");
    pool.install(|| sera_dataset::run::generate(&scene, spec, opts, &on))
        .ctx(|| format!("generating into {}", opts.out.display()))
}

/// Joins shard directories into the dataset one run would have written.
///
/// # Errors
/// Shards that do not belong together, or the output directory.
pub fn merge(
    shards: &[std::path::PathBuf],
    out: &Path,
    command: Vec<String>,
) -> Result<DatasetMeta> {
    sera_dataset::run::merge(shards, out, command).ctx(|| format!("merging into {}", out.display()))
}

/// What a dataset run made, as the lines `sera generate` prints.
#[derive(Debug)]
pub struct DatasetSummary<'m> {
    /// The dataset's metadata.
    pub meta: &'m DatasetMeta,
    /// Its directory.
    pub out: &'m Path,
}

impl std::fmt::Display for DatasetSummary<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (meta, c) = (self.meta, &self.meta.counts);
        writeln!(
            f,
            "{} rows in {} motions -> {}",
            c.rows,
            c.motions,
            self.out.join(&meta.file).display()
        )?;
        writeln!(
            f,
            "colliding rows (flag = 0): {} = {:.1}% | rows touching table/self: {} = {:.1}%",
            c.colliding,
            100.0 * meta.collision_ratio,
            c.env_contact,
            100.0 * c.env_contact as f64 / c.rows.max(1) as f64
        )?;
        write!(
            f,
            "{:.1} s, {:.0} samples/s on {} threads; metadata: {}",
            meta.elapsed_s,
            c.rows as f64 / meta.elapsed_s.max(1e-9),
            meta.threads,
            self.out.join("meta.json").display()
        )
    }
}

/// A finished dataset: its metadata, its scene and its table.
#[derive(Debug)]
pub struct Dataset {
    /// `meta.json`.
    pub meta: DatasetMeta,
    /// The scene it was generated on.
    pub scene: Scene,
    /// Its rows.
    pub table: sera_dataset::Table,
}

/// Reads the complete dataset in `dir`.
///
/// # Errors
/// A missing or incomplete dataset, its scene, or its table.
pub fn read(dir: &Path) -> Result<Dataset> {
    let meta =
        sera_dataset::run::read_meta(dir).ctx(|| format!("reading dataset {}", dir.display()))?;
    if !meta.complete {
        return Err(PipelineError::Invalid(format!(
            "dataset {} is not complete",
            dir.display()
        )));
    }
    let scene = Scene::load(&meta.scene).ctx(|| format!("loading scene {}", meta.scene))?;
    let file = dir.join(&meta.file);
    let table = sera_dataset::io::read_table(&file, meta.file_format, &meta.columns)
        .ctx(|| format!("reading {}", file.display()))?;
    Ok(Dataset { meta, scene, table })
}

/// A dataset read as VAE rows.
#[derive(Debug)]
pub struct VaeRows {
    /// Rows `joints…, flag`, row-major.
    pub rows: Vec<f32>,
    /// Joint column names.
    pub names: Vec<String>,
    /// Joint count of each arm.
    pub arms: Vec<usize>,
    /// The dataset's metadata.
    pub meta: DatasetMeta,
}

/// Reads the dataset in `dir` as VAE rows (`joints…, flag`; at most `max_rows`, evenly
/// spaced, 0 = all).
///
/// # Errors
/// As [`read`], or a table without the scene's joint columns.
pub fn vae_rows(dir: &Path, max_rows: usize) -> Result<VaeRows> {
    let d = read(dir)?;
    let v = sera_dataset::vae_rows(&d.table, &d.scene, max_rows)
        .ctx(|| format!("dataset {}", dir.display()))?;
    Ok(VaeRows {
        rows: v.rows,
        names: v.names,
        arms: v.arms,
        meta: d.meta,
    })
}
