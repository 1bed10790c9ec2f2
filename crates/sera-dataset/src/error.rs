//! The one error type of `sera-dataset`.

use std::path::PathBuf;

/// Errors from generating, writing, reading or merging datasets.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// File-system error on a dataset file.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// Parquet encoding/decoding error.
    #[error("{path}: parquet: {message}")]
    Parquet {
        /// The file.
        path: PathBuf,
        /// The library's message.
        message: String,
    },
    /// A dataset file does not have the expected content (column, type, value).
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong (names the column / line / value).
        message: String,
    },
    /// An invalid generation setting (names the field and the value).
    #[error("dataset setting '{field}' = {value}: {message}")]
    Setting {
        /// The field.
        field: &'static str,
        /// The value as text.
        value: String,
        /// Why it is invalid.
        message: String,
    },
    /// Shards that do not fit together.
    #[error("cannot merge: {0}")]
    Merge(String),
    /// A table read for a consumer (the VAE's rows, collision events) lacks a column or
    /// holds a value it cannot use.
    #[error("dataset column '{column}': {message}")]
    Column {
        /// The column.
        column: String,
        /// What is wrong (row and value when one is).
        message: String,
    },
}

/// `Result` with [`DatasetError`].
pub type Result<T> = std::result::Result<T, DatasetError>;

pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::Io {
        path: path.to_owned(),
        source,
    }
}
