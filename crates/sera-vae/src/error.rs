//! The VAE's one error type: files, data and settings.

use std::path::PathBuf;

/// Errors of model files, training data and settings.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum VaeError {
    /// File-system error.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A malformed `config.json` or safetensors file.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A tensor missing, of the wrong type, or of another shape than the config says.
    #[error("{path}: tensor '{tensor}': {message} (config.json and model.safetensors do not belong together)")]
    Mismatch {
        /// The weights file.
        path: PathBuf,
        /// The tensor.
        tensor: String,
        /// Expected vs found.
        message: String,
    },
    /// Training data that does not fit the model.
    #[error("training data: {0}")]
    Data(String),
    /// An architecture or training setting out of its range.
    #[error("setting '{field}' = {value}: must be {allowed}")]
    Setting {
        /// The field (the command's flag of the same name).
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
}

/// `Result` with [`VaeError`].
pub type Result<T> = std::result::Result<T, VaeError>;
