//! `sera bench table1` as a step: every method on the same seeded, certified scenarios,
//! written as `table1.json`, `table1.md` and its figures.

use std::path::{Path, PathBuf};

use sera_baselines::DrrtSettings;
use sera_bench::load::Loaded;
use sera_bench::table::Machine;
use sera_bench::{Experiment, Method, Table1};

use crate::error::{create_dir, Result};
use crate::progress::Progress;

/// Where the inputs of a table came from (recorded in its `configuration`).
#[derive(Debug, Clone, Default)]
pub struct TableSources {
    /// The model directory.
    pub model: Option<PathBuf>,
    /// The latent roadmap.
    pub graph: Option<PathBuf>,
    /// sera's roadmap, when not the latent one.
    pub sera_graph: Option<PathBuf>,
    /// MPNet's networks.
    pub mpnet: Option<PathBuf>,
}

/// Table 1's methods when none are named: sera, sera-paper, DRRT*, MPNet (with its
/// networks), the joint-space ablation, the omniscient bound.
pub fn default_methods(with_mpnet: bool) -> Vec<Method> {
    let mut m = vec![Method::Sera, Method::SeraPaper, Method::Drrt];
    if with_mpnet {
        m.push(Method::Mpnet);
    }
    m.extend([Method::SeraJoint, Method::Omniscient]);
    m
}

/// The methods a table runs: those `named` (a method named twice runs once, where it was
/// first named), else [`default_methods`].
///
/// ```
/// use sera_bench::Method;
/// let m = sera_pipeline::table1::methods(Some(vec![Method::Drrt, Method::Sera, Method::Drrt]), false);
/// assert_eq!(m, vec![Method::Drrt, Method::Sera]);
/// assert_eq!(sera_pipeline::table1::methods(None, false), sera_pipeline::table1::default_methods(false));
/// ```
pub fn methods(named: Option<Vec<Method>>, with_mpnet: bool) -> Vec<Method> {
    let mut methods = named.unwrap_or_else(|| default_methods(with_mpnet));
    let mut seen = Vec::new();
    methods.retain(|m| {
        let first = !seen.contains(m);
        seen.push(*m);
        first
    });
    methods
}

/// Runs `exp` on `loaded` on `threads` workers and returns the table.
///
/// # Errors
/// The runner's.
pub fn run(
    loaded: &Loaded,
    exp: Experiment,
    sources: &TableSources,
    threads: Option<usize>,
    progress: &dyn Progress,
) -> Result<Table1> {
    let pool = crate::pool(threads)?;
    let t0 = std::time::Instant::now();
    let episodes = pool
        .install(|| crate::episodes::run_experiment(loaded, &exp, progress, &|_, _, _| Ok(())))?;
    let size = |m: &Option<sera_graph::Roadmap>| {
        m.as_ref()
            .map(|m| serde_json::json!({"nodes": m.nodes.len(), "edges": m.edges.len()}))
    };
    let configuration = serde_json::json!({
        "controller": loaded.settings,
        "perception": loaded.perception,
        "drrt": DrrtSettings::default(),
        "sensor_model": loaded.model.record(),
        "sensors": loaded.sites.len(),
        "roadmap": size(&loaded.roadmap),
        "sera_roadmap": size(&loaded.sera_roadmap),
        "joint_space_roadmap": size(&loaded.joint_roadmap),
        "model": sources.model,
        "graph": sources.graph,
        "sera_graph": sources.sera_graph,
        "mpnet": sources.mpnet,
    });
    Ok(Table1::new(
        exp,
        episodes,
        configuration,
        Machine::here(pool.current_num_threads()),
        t0.elapsed().as_secs_f64(),
    ))
}

/// Writes `table1.json`, `table1.md` and the figures of `t` into `out`.
///
/// # Errors
/// The directory or a file cannot be written.
pub fn write(t: &Table1, out: &Path) -> Result<()> {
    create_dir(out)?;
    t.save(out)?;
    sera_plot::table1::table1(out, t)?;
    Ok(())
}

/// Joins the `table1.json` of shard directories into one table.
///
/// # Errors
/// A file that cannot be read, or shards that do not belong together.
pub fn merge(dirs: &[PathBuf]) -> Result<Table1> {
    let parts = dirs
        .iter()
        .map(|d| {
            let f = d.join("table1.json");
            Table1::load(&f).map(|t| (f, t))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Table1::merge(parts)?)
}
