//! Saving and loading: `mpnet.safetensors` (the weights) beside `mpnet.json` (the
//! architecture, how it was trained and from what).
//!
//! Tensor names: `encoder.{i}.weight` `[inputs, outputs]`, `encoder.{i}.bias`
//! `[outputs]`, the same for `planner.{i}`; all `F32`. Loading checks every tensor against
//! the architecture in `mpnet.json` and names the first that does not match.

use std::path::{Path, PathBuf};

use safetensors::SafeTensors;
use sera_vae::net::Dense;
use serde::{Deserialize, Serialize};

use super::net::{Mpnet, MpnetConfig, TrainReport, TrainSettings};

/// Weights file name.
pub const WEIGHTS_FILE: &str = "mpnet.safetensors";
/// Card file name.
pub const CARD_FILE: &str = "mpnet.json";

/// Errors of MPNet model files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MpnetError {
    /// File-system error.
    #[error("{path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A malformed card or weights file.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A tensor error (missing, wrong shape).
    #[error(transparent)]
    Tensor(#[from] sera_vae::io::VaeError),
}

/// What `mpnet.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MpnetCard {
    /// Architecture.
    pub config: MpnetConfig,
    /// Training settings.
    pub training: TrainSettings,
    /// Training record.
    pub report: TrainReport,
    /// Where the demonstrations came from (scene, counts, expert, the command and seed).
    pub provenance: serde_json::Value,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> MpnetError + '_ {
    move |source| MpnetError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Saves `net` and `card` into `dir`.
///
/// # Errors
/// I/O errors.
pub fn save(dir: &Path, net: &Mpnet, card: &MpnetCard) -> Result<(), MpnetError> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut tensors = Vec::new();
    for (part, layers) in [("encoder", &net.encoder), ("planner", &net.planner)] {
        for (i, l) in layers.iter().enumerate() {
            tensors.push((
                format!("{part}.{i}.weight"),
                vec![l.inputs, l.outputs],
                l.w.clone(),
            ));
            tensors.push((format!("{part}.{i}.bias"), vec![l.outputs], l.b.clone()));
        }
    }
    sera_vae::io::write_tensors(&dir.join(WEIGHTS_FILE), &tensors)?;
    let mut card = card.clone();
    card.config = net.config.clone();
    let path = dir.join(CARD_FILE);
    let json = serde_json::to_string_pretty(&card).map_err(|e| MpnetError::Format {
        path: path.clone(),
        message: e.to_string(),
    })?;
    sera_vae::io::write_atomic(&path, json.as_bytes())?;
    Ok(())
}

/// Loads the networks and card from `dir`.
///
/// # Errors
/// Missing or malformed files, tensors that do not fit the card's architecture.
pub fn load(dir: &Path) -> Result<(Mpnet, MpnetCard), MpnetError> {
    let card_path = dir.join(CARD_FILE);
    let text = std::fs::read_to_string(&card_path).map_err(io(&card_path))?;
    let card: MpnetCard = serde_json::from_str(&text).map_err(|e| MpnetError::Format {
        path: card_path.clone(),
        message: e.to_string(),
    })?;
    let path = dir.join(WEIGHTS_FILE);
    let bytes = std::fs::read(&path).map_err(io(&path))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| MpnetError::Format {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let (e, p) = card.config.shapes();
    let layers = |part: &str, shapes: &[(usize, usize)]| -> Result<Vec<Dense>, MpnetError> {
        shapes
            .iter()
            .enumerate()
            .map(|(i, &(inputs, outputs))| {
                let w = sera_vae::io::read_tensor(
                    &st,
                    &path,
                    &format!("{part}.{i}.weight"),
                    &[inputs, outputs],
                )?;
                let b =
                    sera_vae::io::read_tensor(&st, &path, &format!("{part}.{i}.bias"), &[outputs])?;
                Ok(Dense {
                    inputs,
                    outputs,
                    w,
                    b,
                })
            })
            .collect()
    };
    let net = Mpnet {
        encoder: layers("encoder", &e)?,
        planner: layers("planner", &p)?,
        config: card.config.clone(),
    };
    Ok((net, card))
}
