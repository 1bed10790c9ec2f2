//! # sera-bench: the experiment layer
//!
//! Everything a benchmark of sera needs, as a library: the [`Method`]s it compares and how
//! each is built, the seeded parallel episode [`runner`] and its [`Episode`] record, the
//! [`omniscient`] bound that certifies scenarios and gives their reference time T\*, the
//! [`stats`] (Wilson intervals, quantiles) and [`table`] (Table 1 as markdown, JSON and
//! plots). `sera run` and `sera bench table1` are thin layers over it.
//!
//! What a benchmark's claims rest on — which scenarios are drawn, which are certified, who
//! was at fault in a collision — never depends on which method runs: scenarios come from
//! `sera_sim::generate`, certificates from [`omniscient::certify`] once per scenario, and
//! faults from the simulator's ground truth.

pub mod load;
pub mod method;
pub mod omniscient;
pub mod perception;
pub mod record;
pub mod runner;
pub mod speed;
pub mod stats;
pub mod table;

pub use method::{Inputs, Method, Needs};
pub use omniscient::{
    certify, Certificate, OmniscientController, OmniscientSettings, SpaceTimeMap,
};
pub use runner::{draw, run, run_drawn, Drawn, Episode, Experiment, Shard};
pub use table::Table1;

/// Errors of the experiment layer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// Inputs or settings that cannot work.
    #[error("{0}")]
    Invalid(String),
    /// A file that could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What went wrong.
        message: String,
    },
}
