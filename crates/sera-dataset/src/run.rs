//! Generating a dataset into a directory, with atomic writes, resume and shards; merging
//! shards.
//!
//! Layout of `DIR`:
//! * `samples.parquet` (or `samples.csv`) — the data, written as `*.tmp` and renamed when
//!   complete;
//! * `meta.json` — written last (also via rename), with `"complete": true`: a directory
//!   without it holds no finished dataset;
//! * `.parts/` while running — one finished Parquet file per chunk plus `spec.json`;
//!   `--resume` keeps the finished chunks and generates the rest. Removed at the end.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use rayon::prelude::*;
use sera_scene::Scene;
use serde::{Deserialize, Serialize};

use crate::error::{io, DatasetError, Result};
use crate::generate::{schema, Counts, Generator};
use crate::io::{read_tables, Format, TableWriter};
use crate::spec::DatasetSpec;
use crate::table::ColumnType;

/// `i` of `n` disjoint slices of the chunks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 0-based index.
    pub index: u64,
    /// Number of shards.
    pub count: u64,
}

impl Shard {
    /// Parses `i/n`.
    ///
    /// # Errors
    /// [`DatasetError::Setting`] for a malformed text or `i ≥ n`.
    pub fn parse(text: &str) -> Result<Self> {
        let bad = |m: &str| DatasetError::Setting {
            field: "shard",
            value: text.to_owned(),
            message: m.to_owned(),
        };
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| bad("expected i/n, e.g. 0/4"))?;
        let index: u64 = i.trim().parse().map_err(|_| bad("i is not a number"))?;
        let count: u64 = n.trim().parse().map_err(|_| bad("n is not a number"))?;
        if count == 0 || index >= count {
            return Err(bad("need 0 <= i < n"));
        }
        Ok(Self { index, count })
    }

    /// The chunk range `[start, end)` of this shard among `chunks`.
    pub fn range(&self, chunks: u64) -> (u64, u64) {
        // In u128: `index * chunks` overflows u64 for shard numbers near u64::MAX.
        let at = |i: u64| (u128::from(i) * u128::from(chunks) / u128::from(self.count)) as u64;
        (at(self.index), at(self.index + 1))
    }
}

/// `meta.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetMeta {
    /// `sera-dataset/1`.
    pub format_version: String,
    /// `sera X.Y.Z`.
    pub software: String,
    /// The command line that generated it.
    pub command: Vec<String>,
    /// Scene spec (`builtin:NAME` or a path) and its name.
    pub scene: String,
    /// [`Scene::fingerprint`] of the scene it was generated on (empty in files written
    /// before it was recorded).
    #[serde(default)]
    pub scene_fingerprint: String,
    /// The settings.
    pub spec: DatasetSpec,
    /// Set for a shard.
    pub shard: Option<Shard>,
    /// Chunks `[start, end)` in this directory.
    pub chunks: [u64; 2],
    /// Data file name.
    pub file: String,
    /// Its format.
    pub file_format: Format,
    /// Row counts.
    pub counts: Counts,
    /// `colliding / rows`.
    pub collision_ratio: f64,
    /// Column names and types.
    pub columns: Vec<(String, ColumnType)>,
    /// What one row is.
    pub sample: String,
    /// Wall-clock generation time (s).
    pub elapsed_s: f64,
    /// Threads used.
    pub threads: usize,
    /// `true` once the data file is complete.
    pub complete: bool,
}

/// The definition of a sample written into `meta.json`.
pub const SAMPLE_DEFINITION: &str = "one row = both arms' joint values at one instant of a synchronous straight-line \
joint-space motion (sampled every spec.sample_period_s); flag = 1 safe / 0 arm_1 and arm_2 touch or overlap (paper I_F); \
clearance_m = arm-arm distance (0 when colliding), signed_distance_m < 0 = penetration depth; contact_* = closest/contact \
point on arm_2 (world and link frame), other_* = on arm_1; env_contact = either arm touches the table or itself";

/// What to do.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Output directory.
    pub out: PathBuf,
    /// File format.
    pub format: Format,
    /// Only this slice of the chunks.
    pub shard: Option<Shard>,
    /// Continue an interrupted run in `out`.
    pub resume: bool,
    /// The command line, for `meta.json`.
    pub command: Vec<String>,
    /// The scene spec string, for `meta.json`.
    pub scene_spec: String,
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Reads `DIR/meta.json`.
///
/// # Errors
/// I/O errors or a malformed file.
pub fn read_meta(dir: &Path) -> Result<DatasetMeta> {
    let p = dir.join("meta.json");
    let text = std::fs::read_to_string(&p).map_err(io(&p))?;
    serde_json::from_str(&text).map_err(|e| DatasetError::Format {
        path: p,
        message: e.to_string(),
    })
}

/// Checks that the run recorded in `old` (an unfinished run's `spec.json`, or a finished
/// dataset's metadata) is the one `new` asks for, naming the first thing that differs: the
/// scene, the shard, the format, or a field of the settings.
fn resume_matches(old: &serde_json::Value, new: &serde_json::Value, dir: &Path) -> Result<()> {
    let differs = |what: String, was: &serde_json::Value, now: &serde_json::Value| {
        Err(DatasetError::Setting {
            field: "resume",
            value: dir.display().to_string(),
            message: format!("the run there has {what} = {was}, this one {now}: resume it with the same settings, or choose another --out"),
        })
    };
    let null = serde_json::Value::Null;
    for key in ["scene", "shard", "format", "spec"] {
        let (was, now) = (old.get(key).unwrap_or(&null), new.get(key).unwrap_or(&null));
        if was == now {
            continue;
        }
        if let (Some(a), Some(b)) = (was.as_object(), now.as_object()) {
            for (field, v) in b {
                let w = a.get(field).unwrap_or(&null);
                if w != v {
                    return differs(format!("{key}.{field}"), w, v);
                }
            }
        }
        let what = if key == "scene" {
            "scene fingerprint".to_string()
        } else {
            key.to_string()
        };
        return differs(what, was, now);
    }
    Ok(())
}

/// Generates a dataset (or one shard of it) into `opts.out`. `progress(rows_done, rows_total)`
/// is called from worker threads as chunks finish.
///
/// # Errors
/// Invalid settings, a non-empty output directory without `resume`, a resume against
/// different settings, I/O and encoding errors.
pub fn generate(
    scene: &Scene,
    spec: &DatasetSpec,
    opts: &RunOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<DatasetMeta> {
    spec.validate()?;
    if scene.arms.len() != 2 {
        return Err(DatasetError::Setting {
            field: "scene",
            value: scene.name.clone(),
            message: format!(
                "datasets need exactly two arms, the scene has {}",
                scene.arms.len()
            ),
        });
    }
    if let Some(s) = opts.shard {
        if s.count > spec.chunks() {
            return Err(DatasetError::Setting {
                field: "shard",
                value: format!("{}/{}", s.index, s.count),
                message: format!(
                    "{} shards of {} chunks would leave shards empty: at most {} (or a smaller chunk_rows)",
                    s.count,
                    spec.chunks(),
                    spec.chunks()
                ),
            });
        }
    }
    let start = Instant::now();
    let dir = &opts.out;
    let parts = dir.join(".parts");
    let meta_path = dir.join("meta.json");
    let fingerprint = scene.fingerprint();
    // Everything that shapes the output: a resume must match it all.
    let shape = serde_json::json!({
        "spec": spec,
        "shard": opts.shard,
        "format": opts.format,
        "scene": fingerprint,
    });
    if meta_path.exists() {
        let meta = read_meta(dir)?;
        if opts.resume && meta.complete {
            let done = serde_json::json!({
                "spec": meta.spec,
                "shard": meta.shard,
                "format": meta.file_format,
                "scene": meta.scene_fingerprint,
            });
            resume_matches(&done, &shape, dir)?;
            return Ok(meta);
        }
        return Err(DatasetError::Setting {
            field: "out",
            value: dir.display().to_string(),
            message: "already holds a finished dataset; choose another --out".into(),
        });
    }
    std::fs::create_dir_all(&parts).map_err(io(&parts))?;
    let spec_path = parts.join("spec.json");
    let spec_json = serde_json::to_string_pretty(&shape).map_err(|e| DatasetError::Format {
        path: spec_path.clone(),
        message: e.to_string(),
    })?;
    let has_parts = std::fs::read_dir(&parts)
        .map_err(io(&parts))?
        .next()
        .is_some();
    if has_parts && !opts.resume {
        return Err(DatasetError::Setting {
            field: "out",
            value: dir.display().to_string(),
            message:
                "holds an unfinished run; add --resume to continue it, or choose another --out"
                    .into(),
        });
    }
    if spec_path.exists() {
        let old = std::fs::read_to_string(&spec_path).map_err(io(&spec_path))?;
        let old: serde_json::Value = serde_json::from_str(&old).unwrap_or_default();
        resume_matches(&old, &shape, dir)?;
    } else {
        write_atomic(&spec_path, spec_json.as_bytes())?;
    }

    let (c0, c1) = opts
        .shard
        .map_or((0, spec.chunks()), |s| s.range(spec.chunks()));
    let total_rows: u64 = (c0..c1).map(|k| spec.chunk_len(k)).sum();
    let part_path = |k: u64| parts.join(format!("chunk-{k:08}.parquet"));
    let done = AtomicU64::new(
        (c0..c1)
            .filter(|&k| part_path(k).exists())
            .map(|k| spec.chunk_len(k))
            .sum(),
    );
    progress(done.load(Ordering::Relaxed), total_rows);
    let generator = Generator::new(scene, spec.clone())?;
    let columns = schema(scene);
    (c0..c1).into_par_iter().try_for_each(|k| -> Result<()> {
        let path = part_path(k);
        if path.exists() {
            return Ok(());
        }
        let table = generator.chunk(k);
        let tmp = path.with_extension("tmp");
        let mut w = TableWriter::create(&tmp, Format::Parquet, &columns)?;
        w.write(&table)?;
        w.finish()?;
        std::fs::rename(&tmp, &path).map_err(io(&path))?;
        let d = done.fetch_add(spec.chunk_len(k), Ordering::Relaxed) + spec.chunk_len(k);
        progress(d, total_rows);
        Ok(())
    })?;

    // Assemble the data file from the parts, in chunk order: one row group per chunk.
    let file = format!("samples.{}", opts.format.extension());
    let data_path = dir.join(&file);
    let tmp = dir.join(format!("{file}.tmp"));
    let mut w = TableWriter::create(&tmp, opts.format, &columns)?;
    let mut counts = Counts::default();
    for k in c0..c1 {
        read_tables(&part_path(k), Format::Parquet, &columns, usize::MAX, |t| {
            counts.add(&Counts::of(&t));
            w.write(&t)
        })?;
    }
    w.finish()?;
    std::fs::rename(&tmp, &data_path).map_err(io(&data_path))?;
    let meta = DatasetMeta {
        format_version: "sera-dataset/1".into(),
        software: format!("sera {}", env!("CARGO_PKG_VERSION")),
        command: opts.command.clone(),
        scene: opts.scene_spec.clone(),
        scene_fingerprint: fingerprint.clone(),
        spec: spec.clone(),
        shard: opts.shard,
        chunks: [c0, c1],
        file,
        file_format: opts.format,
        counts,
        collision_ratio: counts.collision_ratio(),
        columns,
        sample: SAMPLE_DEFINITION.into(),
        elapsed_s: start.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        complete: true,
    };
    let json = serde_json::to_string_pretty(&meta).map_err(|e| DatasetError::Format {
        path: meta_path.clone(),
        message: e.to_string(),
    })?;
    write_atomic(&meta_path, json.as_bytes())?;
    std::fs::remove_dir_all(&parts).map_err(io(&parts))?;
    Ok(meta)
}

/// Joins shard directories into `out`, producing the file a single run would have written.
///
/// # Errors
/// [`DatasetError::Merge`] when the shards differ in scene, settings or format, overlap,
/// or leave a gap; I/O and encoding errors.
pub fn merge(shards: &[PathBuf], out: &Path, command: Vec<String>) -> Result<DatasetMeta> {
    let start = Instant::now();
    let mut metas: Vec<(DatasetMeta, &PathBuf)> = shards
        .iter()
        .map(|d| read_meta(d).map(|m| (m, d)))
        .collect::<Result<_>>()?;
    let Some((first, _)) = metas.first().cloned() else {
        return Err(DatasetError::Merge("no shard directories given".into()));
    };
    for (m, d) in &metas {
        if !m.complete {
            return Err(DatasetError::Merge(format!(
                "{} is not complete",
                d.display()
            )));
        }
        if m.spec != first.spec
            || m.scene != first.scene
            || m.scene_fingerprint != first.scene_fingerprint
            || m.file_format != first.file_format
            || m.columns != first.columns
        {
            return Err(DatasetError::Merge(format!(
                "{} was generated with other settings, scene or format than {}",
                d.display(),
                shards[0].display()
            )));
        }
    }
    metas.sort_by_key(|(m, _)| m.chunks[0]);
    let mut next = 0;
    for (m, d) in &metas {
        if m.chunks[0] != next {
            return Err(DatasetError::Merge(format!(
                "chunks {next}..{} are missing or overlap (next shard {} starts at {})",
                m.chunks[0],
                d.display(),
                m.chunks[0]
            )));
        }
        next = m.chunks[1];
    }
    if next != first.spec.chunks() {
        return Err(DatasetError::Merge(format!(
            "the shards cover chunks 0..{next} of 0..{}",
            first.spec.chunks()
        )));
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let meta_path = out.join("meta.json");
    if meta_path.exists() {
        return Err(DatasetError::Merge(format!(
            "{} already holds a dataset",
            out.display()
        )));
    }
    let data_path = out.join(&first.file);
    let tmp = out.join(format!("{}.tmp", first.file));
    let mut w = TableWriter::create(&tmp, first.file_format, &first.columns)?;
    let mut counts = Counts::default();
    for (m, d) in &metas {
        let chunk_rows = m.spec.chunk_rows as usize;
        // CSV blocks are re-cut at chunk boundaries so that row groups match a single run.
        read_tables(
            &d.join(&m.file),
            m.file_format,
            &m.columns,
            chunk_rows,
            |t| {
                counts.add(&Counts::of(&t));
                w.write(&t)
            },
        )?;
    }
    w.finish()?;
    std::fs::rename(&tmp, &data_path).map_err(io(&data_path))?;
    let meta = DatasetMeta {
        command,
        shard: None,
        chunks: [0, first.spec.chunks()],
        counts,
        collision_ratio: counts.collision_ratio(),
        elapsed_s: start.elapsed().as_secs_f64(),
        ..first
    };
    let json = serde_json::to_string_pretty(&meta).map_err(|e| DatasetError::Format {
        path: meta_path.clone(),
        message: e.to_string(),
    })?;
    write_atomic(&meta_path, json.as_bytes())?;
    Ok(meta)
}
