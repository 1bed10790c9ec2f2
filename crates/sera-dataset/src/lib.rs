//! # sera-dataset: labelled samples of the dual-arm configuration space
//!
//! The fourth step of sera's data flow (Algorithm block 1's data and the VAE's training
//! set). [`Generator`] moves both arms stochastically and records labelled samples (see
//! [`generate`] for exactly what one sample is); [`io`] writes them as Parquet or CSV that
//! pandas and polars read, and reads them back; [`run`] generates into a directory with
//! atomic writes, resume and shards, and merges shards.

mod error;
pub mod generate;
pub mod io;
pub mod run;
mod spec;
mod table;
pub mod views;

pub use error::{DatasetError, Result};
pub use generate::{schema, Counts, Generator};
pub use spec::DatasetSpec;
pub use table::{Column, ColumnData, ColumnType, Table};
pub use views::{collision_events, joint_columns, vae_rows, Events, VaeRows};
