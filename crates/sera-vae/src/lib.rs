//! # sera-vae: the manifold of the dual-arm configuration space
//!
//! Algorithm blocks 2–3 of the SERA paper: a variational autoencoder with encoder and
//! decoder MLPs of {450, 250, 100} units maps the 13-D samples (12 joint angles + the
//! collision flag I_F) to a 2-D latent plane and back.
//!
//! The network is written directly on a fast matrix product (`gemm`) instead of an
//! autograd framework: on this project's 2-core machine candle 0.11 trained the same
//! network at 11,300 samples/s (batch 256) and decoded 215,000 points/s, below the targets
//! of 37,500 and 400,000 (see the README for the figures of this implementation).
//! Gradients are checked against finite differences in the tests.

pub mod eval;
pub mod fit;
pub mod io;
pub mod model;
pub mod net;
pub mod train;

pub use fit::{fit, EpochRecord, FitEvent, FitOutcome, FitRequest};
pub use io::{load, save, ModelCard, VaeError};
pub use model::{Normalizer, Scratch, Vae, VaeConfig};
pub use train::{Losses, TrainConfig, Trainer};
