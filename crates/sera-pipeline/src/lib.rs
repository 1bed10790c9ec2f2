//! # sera-pipeline: sera's stages as steps, files in and files out
//!
//! The step between the libraries and the command line: each function here is what one of
//! `sera`'s subcommands does, taking a typed request and returning what it made (with a
//! `Display` of the lines the command prints), so that a program — or the demo — runs a
//! stage exactly as the command line does, without parsing arguments:
//!
//! | subcommand | step |
//! |---|---|
//! | `sera generate`, `sera dataset merge` | [`dataset::generate`], [`dataset::merge`] |
//! | `sera place-sensors` | [`place::place_sensors`] |
//! | `sera train`, `sera evaluate-vae` | [`vae::train`], [`vae::evaluate`] |
//! | `sera build-graph` | [`graph::build`] |
//! | `sera train-mpnet` | [`mpnet::train`] |
//! | `sera run` | [`inputs::load`], [`episodes::run`] |
//! | `sera bench table1` | [`table1::run`], [`table1::write`] |
//! | `sera demo` | [`demo::run`] |
//!
//! Stages never print: they report to a [`Progress`] (bars on a terminal with
//! [`progress::Terminal`], nothing with [`progress::Silent`]).

pub mod dataset;
pub mod demo;
pub mod episodes;
pub mod error;
pub mod faults;
pub mod graph;
pub mod inputs;
pub mod mpnet;
pub mod place;
pub mod progress;
pub mod table1;
pub mod vae;

pub use error::{PipelineError, Result};
pub use progress::{Progress, Silent, Terminal};

/// A rayon pool of `threads` workers (all cores when `None`).
///
/// # Errors
/// The threads cannot start.
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    Ok(rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()?)
}
