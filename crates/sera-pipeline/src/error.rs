//! The stages' one error type: each step's own error, or a file, with what was being done.

use std::path::Path;

/// What went wrong in a stage; [`PipelineError::Context`] says what it was doing (its
/// `source` chain reads "loading model m: reading m/config.json: …").
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// Inputs that cannot work together (named in the message).
    #[error("{0}")]
    Invalid(String),
    /// A file or directory that could not be read or written.
    #[error("{what} {path}")]
    Io {
        /// "writing", "creating", …
        what: &'static str,
        /// The file.
        path: std::path::PathBuf,
        /// The system's error.
        #[source]
        source: std::io::Error,
    },
    /// JSON that could not be written.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// Worker threads that could not start.
    #[error("starting worker threads")]
    Threads(#[from] rayon::ThreadPoolBuildError),
    /// The scene.
    #[error(transparent)]
    Scene(#[from] sera_scene::SceneError),
    /// The sensors.
    #[error(transparent)]
    Sensors(#[from] sera_sensors::SensorError),
    /// The dataset.
    #[error(transparent)]
    Dataset(#[from] sera_dataset::DatasetError),
    /// The VAE.
    #[error(transparent)]
    Vae(#[from] sera_vae::VaeError),
    /// The roadmap.
    #[error(transparent)]
    Graph(#[from] sera_graph::GraphError),
    /// The simulator.
    #[error(transparent)]
    Sim(#[from] sera_sim::SimError),
    /// MPNet's files.
    #[error(transparent)]
    Mpnet(#[from] sera_baselines::mpnet::io::MpnetError),
    /// The benchmark.
    #[error(transparent)]
    Bench(#[from] sera_bench::BenchError),
    /// A figure.
    #[error(transparent)]
    Plot(#[from] sera_plot::PlotError),
    /// What the stage was doing when `source` happened.
    #[error("{context}")]
    Context {
        /// "loading model m", "demo stage 'dataset'", …
        context: String,
        /// What happened.
        #[source]
        source: Box<PipelineError>,
    },
}

/// This crate's results.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

/// `.ctx(|| "what was being done")` on any step's result.
pub trait Ctx<T> {
    /// Wraps the error in [`PipelineError::Context`].
    ///
    /// # Errors
    /// The wrapped error.
    fn ctx(self, context: impl FnOnce() -> String) -> Result<T>;
}

impl<T, E: Into<PipelineError>> Ctx<T> for std::result::Result<T, E> {
    fn ctx(self, context: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| PipelineError::Context {
            context: context(),
            source: Box::new(e.into()),
        })
    }
}

/// `std::fs::create_dir_all`, naming the directory on failure.
///
/// # Errors
/// The directory cannot be created.
pub fn create_dir(path: &Path) -> Result<()> {
    std::fs::create_dir_all(path).map_err(|source| PipelineError::Io {
        what: "creating",
        path: path.to_path_buf(),
        source,
    })
}

/// Writes `bytes` to `path` whole or not at all (a temporary file beside it, renamed over
/// it), naming the file on failure.
///
/// # Errors
/// The file cannot be written.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| PipelineError::Io {
        what: "writing",
        path: path.to_path_buf(),
        source,
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

/// Pretty JSON of `value`, written with [`write_atomic`].
///
/// # Errors
/// The file cannot be written.
pub fn write_json<T: serde::Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    write_atomic(path, serde_json::to_string_pretty(value)?.as_bytes())
}
