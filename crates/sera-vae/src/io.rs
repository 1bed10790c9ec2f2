//! Saving and loading: `model.safetensors` (the weights) beside `config.json` (architecture,
//! normaliser, training settings, provenance, metrics).
//!
//! Tensor names and shapes: `encoder.{i}.weight` `[inputs, outputs]` (row-major, used as
//! `y = x W + b`), `encoder.{i}.bias` `[outputs]`, the same for `decoder.{i}`, and
//! `normalizer.mean` / `normalizer.std` `[joints]`; all `F32`. Loading checks every tensor
//! against the architecture in `config.json` and names the first that does not match.

use std::collections::BTreeMap;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use crate::model::{Normalizer, Vae, VaeConfig};
use crate::net::Dense;
use crate::train::{Moments, TrainConfig};

pub use crate::error::{Result, VaeError};

/// Weights file name.
pub const MODEL_FILE: &str = "model.safetensors";
/// Config file name.
pub const CONFIG_FILE: &str = "config.json";

/// `config.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelCard {
    /// `sera-vae/1`.
    pub format_version: String,
    /// `sera X.Y.Z`.
    pub software: String,
    /// Architecture and loss weights.
    pub vae: VaeConfig,
    /// Joint normalisation.
    pub normalizer: Normalizer,
    /// Training settings (seed included).
    pub train: TrainConfig,
    /// Names of the input joint columns, in order; the flag follows.
    pub joint_columns: Vec<String>,
    /// Free-form provenance: dataset metadata, command line, split sizes.
    pub provenance: serde_json::Value,
    /// Final metrics (validation losses, epochs, throughput…).
    pub metrics: serde_json::Value,
    /// Tensor names and shapes in the weights file.
    pub tensors: BTreeMap<String, Vec<usize>>,
    /// Where the training samples' latent means lie: `[x_min, x_max, y_min, y_max]` of the
    /// 0.5%–99.5% quantiles per axis (the box the roadmap samples).
    #[serde(default)]
    pub latent_box: Option<[f64; 4]>,
}

/// The scene a card names when its dataset recorded none (cards from before scenes had
/// names, and models trained on rows from elsewhere).
pub const DEFAULT_SCENE: &str = "builtin:dual_manipulator_h";

impl ModelCard {
    /// The scene the model's dataset was generated in: `provenance.dataset.scene` (a
    /// `sera_scene::Scene::load` spec), [`DEFAULT_SCENE`] when the card records none.
    ///
    /// # Errors
    /// [`VaeError::Format`] when the field is there but not a string (`dir`: the model's
    /// directory, for the message).
    pub fn scene_spec(&self, dir: &Path) -> Result<&str> {
        match self.provenance.get("dataset").and_then(|d| d.get("scene")) {
            None | Some(serde_json::Value::Null) => Ok(DEFAULT_SCENE),
            Some(serde_json::Value::String(s)) => Ok(s),
            Some(other) => Err(VaeError::Format {
                path: dir.join(CONFIG_FILE),
                message: format!("provenance.dataset.scene is {other}, not a scene spec string"),
            }),
        }
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> VaeError + '_ {
    move |source| VaeError::Io {
        path: path.to_owned(),
        source,
    }
}

fn bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Named tensors of a model (and optionally of Adam moments and a best copy) as
/// `(name, shape, data)`.
fn named(prefix: &str, vae: &Vae) -> Vec<(String, Vec<usize>, Vec<f32>)> {
    let mut out = Vec::new();
    for (part, layers) in [("encoder", &vae.encoder), ("decoder", &vae.decoder)] {
        for (i, l) in layers.iter().enumerate() {
            out.push((
                format!("{prefix}{part}.{i}.weight"),
                vec![l.inputs, l.outputs],
                l.w.clone(),
            ));
            out.push((
                format!("{prefix}{part}.{i}.bias"),
                vec![l.outputs],
                l.b.clone(),
            ));
        }
    }
    out.push((
        format!("{prefix}normalizer.mean"),
        vec![vae.config.joints],
        vae.normalizer.mean.clone(),
    ));
    out.push((
        format!("{prefix}normalizer.std"),
        vec![vae.config.joints],
        vae.normalizer.std.clone(),
    ));
    out
}

/// Writes `(name, shape, data)` F32 tensors to a safetensors file at `path` (atomically).
///
/// # Errors
/// I/O and format errors.
pub fn write_tensors(path: &Path, tensors: &[(String, Vec<usize>, Vec<f32>)]) -> Result<()> {
    write_tensors_with(path, tensors, None)
}

/// [`write_tensors`] with string metadata in the file's header.
fn write_tensors_with(
    path: &Path,
    tensors: &[(String, Vec<usize>, Vec<f32>)],
    metadata: Option<std::collections::HashMap<String, String>>,
) -> Result<()> {
    let data: Vec<(String, Vec<usize>, Vec<u8>)> = tensors
        .iter()
        .map(|(n, s, v)| (n.clone(), s.clone(), bytes(v)))
        .collect();
    let views = data
        .iter()
        .map(|(n, s, b)| {
            TensorView::new(Dtype::F32, s.clone(), b)
                .map(|v| (n.clone(), v))
                .map_err(|e| VaeError::Format {
                    path: path.to_owned(),
                    message: e.to_string(),
                })
        })
        .collect::<Result<Vec<_>>>()?;
    let buf = safetensors::serialize(views, metadata).map_err(|e| VaeError::Format {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    write_atomic(path, &buf)
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Saves `vae` into `dir` (`model.safetensors`, then `config.json`).
///
/// # Errors
/// I/O errors.
pub fn save(dir: &Path, vae: &Vae, card: &ModelCard) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let tensors = named("", vae);
    let mut card = card.clone();
    card.vae = vae.config.clone();
    card.normalizer = vae.normalizer.clone();
    card.tensors = tensors
        .iter()
        .map(|(n, s, _)| (n.clone(), s.clone()))
        .collect();
    write_tensors(&dir.join(MODEL_FILE), &tensors)?;
    let json = serde_json::to_string_pretty(&card).map_err(|e| VaeError::Format {
        path: dir.join(CONFIG_FILE),
        message: e.to_string(),
    })?;
    write_atomic(&dir.join(CONFIG_FILE), json.as_bytes())
}

/// Reads F32 tensor `name` of `shape` from `st` (loaded from `path`), naming the tensor and
/// what differs when it is missing or of another type or shape.
///
/// # Errors
/// [`VaeError::Mismatch`].
pub fn read_tensor(st: &SafeTensors, path: &Path, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
    let mismatch = |message: String| VaeError::Mismatch {
        path: path.to_owned(),
        tensor: name.to_owned(),
        message,
    };
    let t = st.tensor(name).map_err(|_| mismatch("missing".into()))?;
    if t.dtype() != Dtype::F32 {
        return Err(mismatch(format!("dtype {:?}, expected F32", t.dtype())));
    }
    if t.shape() != shape {
        return Err(mismatch(format!(
            "shape {:?}, expected {shape:?}",
            t.shape()
        )));
    }
    let v: Vec<f32> = t
        .data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    // A NaN weight decodes every latent to NaN joints that compare as "valid".
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(mismatch(format!("value {i} is {}, not finite", v[i])));
    }
    Ok(v)
}

/// Builds a model of `config` from tensors named with `prefix`.
fn from_tensors(st: &SafeTensors, path: &Path, prefix: &str, config: &VaeConfig) -> Result<Vae> {
    let layers = |part: &str, shapes: Vec<(usize, usize)>| -> Result<Vec<Dense>> {
        shapes
            .into_iter()
            .enumerate()
            .map(|(i, (inputs, outputs))| {
                Ok(Dense {
                    inputs,
                    outputs,
                    w: read_tensor(
                        st,
                        path,
                        &format!("{prefix}{part}.{i}.weight"),
                        &[inputs, outputs],
                    )?,
                    b: read_tensor(st, path, &format!("{prefix}{part}.{i}.bias"), &[outputs])?,
                })
            })
            .collect()
    };
    let encoder = layers("encoder", config.encoder_shapes())?;
    let decoder = layers("decoder", config.decoder_shapes())?;
    let normalizer = Normalizer {
        mean: read_tensor(
            st,
            path,
            &format!("{prefix}normalizer.mean"),
            &[config.joints],
        )?,
        std: read_tensor(
            st,
            path,
            &format!("{prefix}normalizer.std"),
            &[config.joints],
        )?,
    };
    if normalizer.std.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
        return Err(VaeError::Mismatch {
            path: path.to_owned(),
            tensor: format!("{prefix}normalizer.std"),
            message: "standard deviations must be positive and finite".into(),
        });
    }
    Ok(Vae {
        config: config.clone(),
        normalizer,
        encoder,
        decoder,
    })
}

/// Reads `config.json`.
///
/// # Errors
/// I/O or format errors naming the file.
pub fn read_card(dir: &Path) -> Result<ModelCard> {
    let path = dir.join(CONFIG_FILE);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| VaeError::Format {
        path,
        message: e.to_string(),
    })
}

/// Loads a model directory.
///
/// # Errors
/// I/O and format errors, and [`VaeError::Mismatch`] when a tensor does not match the
/// architecture in `config.json`.
pub fn load(dir: &Path) -> Result<(Vae, ModelCard)> {
    let card = read_card(dir)?;
    let path = dir.join(MODEL_FILE);
    let buf = std::fs::read(&path).map_err(io(&path))?;
    let st = SafeTensors::deserialize(&buf).map_err(|e| VaeError::Format {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let vae = from_tensors(&st, &path, "", &card.vae)?;
    if vae.normalizer != card.normalizer {
        return Err(VaeError::Mismatch {
            path,
            tensor: "normalizer.mean/std".into(),
            message: "differs from the normaliser in config.json".into(),
        });
    }
    Ok((vae, card))
}

/// Training state saved after every epoch so that an interrupted run resumes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointState {
    /// Epochs finished.
    pub epochs_done: usize,
    /// Adam steps taken.
    pub steps: u64,
    /// Best validation loss so far and its epoch (1-based).
    pub best: (f64, usize),
    /// Epochs since the best one.
    pub since_best: usize,
    /// Per-epoch records so far.
    pub history: Vec<serde_json::Value>,
    /// The card of the run (architecture, normaliser, settings).
    pub card: ModelCard,
}

/// Checkpoint file names.
pub const CHECKPOINT_FILE: &str = "checkpoint.safetensors";

/// The key of the training state (JSON) in the checkpoint's header.
const STATE_KEY: &str = "sera.checkpoint_state";

/// Writes a checkpoint: current weights, Adam moments and the best weights, with the
/// training state in the same file's header — one file, renamed into place whole, so that
/// no kill can leave weights of one epoch beside the state of another.
///
/// # Errors
/// I/O errors.
pub fn save_checkpoint(
    dir: &Path,
    current: &Vae,
    moments: &[Moments],
    best: &Vae,
    state: &CheckpointState,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut tensors = named("current.", current);
    tensors.extend(named("best.", best));
    let layers = current.encoder.iter().chain(&current.decoder);
    for (i, (l, m)) in layers.zip(moments).enumerate() {
        tensors.push((
            format!("adam.{i}.m.weight"),
            vec![l.inputs, l.outputs],
            m.m.0.clone(),
        ));
        tensors.push((format!("adam.{i}.m.bias"), vec![l.outputs], m.m.1.clone()));
        tensors.push((
            format!("adam.{i}.v.weight"),
            vec![l.inputs, l.outputs],
            m.v.0.clone(),
        ));
        tensors.push((format!("adam.{i}.v.bias"), vec![l.outputs], m.v.1.clone()));
    }
    let path = dir.join(CHECKPOINT_FILE);
    let json = serde_json::to_string(state).map_err(|e| VaeError::Format {
        path: path.clone(),
        message: e.to_string(),
    })?;
    let meta = std::collections::HashMap::from([(STATE_KEY.to_string(), json)]);
    write_tensors_with(&path, &tensors, Some(meta))
}

/// Reads a checkpoint written by [`save_checkpoint`]: `(current, moments, best, state)`.
///
/// # Errors
/// I/O, format and mismatch errors.
pub fn load_checkpoint(dir: &Path) -> Result<(Vae, Vec<Moments>, Vae, CheckpointState)> {
    let path = dir.join(CHECKPOINT_FILE);
    let buf = std::fs::read(&path).map_err(io(&path))?;
    let format = |message: String| VaeError::Format {
        path: path.clone(),
        message,
    };
    let (_, header) = SafeTensors::read_metadata(&buf).map_err(|e| format(e.to_string()))?;
    let text = header
        .metadata()
        .as_ref()
        .and_then(|m| m.get(STATE_KEY))
        .ok_or_else(|| {
            format(format!(
                "no training state ('{STATE_KEY}') in the header: not a checkpoint of this sera"
            ))
        })?;
    let state: CheckpointState =
        serde_json::from_str(text).map_err(|e| format(format!("training state: {e}")))?;
    let st = SafeTensors::deserialize(&buf).map_err(|e| format(e.to_string()))?;
    let cfg = &state.card.vae;
    let current = from_tensors(&st, &path, "current.", cfg)?;
    let best = from_tensors(&st, &path, "best.", cfg)?;
    let mut moments = Vec::new();
    for (i, l) in current.encoder.iter().chain(&current.decoder).enumerate() {
        let w = [l.inputs, l.outputs];
        moments.push(Moments {
            m: (
                read_tensor(&st, &path, &format!("adam.{i}.m.weight"), &w)?,
                read_tensor(&st, &path, &format!("adam.{i}.m.bias"), &[l.outputs])?,
            ),
            v: (
                read_tensor(&st, &path, &format!("adam.{i}.v.weight"), &w)?,
                read_tensor(&st, &path, &format!("adam.{i}.v.bias"), &[l.outputs])?,
            ),
        });
    }
    Ok((current, moments, best, state))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scene_spec_is_read_typed_with_a_default_and_a_named_error() {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/demo/model/config.json"),
        )
        .unwrap();
        let mut card: ModelCard = serde_json::from_str(&text).unwrap();
        let dir = Path::new("m");
        assert_eq!(
            card.scene_spec(dir).unwrap(),
            card.provenance["dataset"]["scene"].as_str().unwrap()
        );
        card.provenance["dataset"]["scene"] = serde_json::json!(7);
        let e = card.scene_spec(dir).unwrap_err().to_string();
        assert!(e.contains("m/config.json") && e.contains("7"), "{e}");
        card.provenance = serde_json::json!({});
        assert_eq!(card.scene_spec(dir).unwrap(), DEFAULT_SCENE);
    }
}
