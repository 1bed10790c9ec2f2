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

pub mod error;
pub mod eval;
pub mod fit;
pub mod io;
pub mod model;
pub mod net;
pub mod train;

/// Sets flush-to-zero and denormals-are-zero for this thread's floating point (x86-64).
///
/// Why: as training converges, gradients and Adam moments drift into the subnormal range,
/// where x86 arithmetic is up to 100× slower; training throughput halved after the first
/// epoch without this. Call it in every thread that trains or infers (e.g. a rayon pool's
/// `start_handler`). Values below ~1e-38 become 0, which changes nothing measurable here.
pub fn flush_denormals() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: only sets the FTZ (bit 15) and DAZ (bit 6) flags of this thread's MXCSR.
    #[allow(deprecated)]
    unsafe {
        use std::arch::x86_64::{_mm_getcsr, _mm_setcsr};
        _mm_setcsr(_mm_getcsr() | 0x8040);
    }
}

pub use fit::{fit, EpochRecord, FitEvent, FitOutcome, FitRequest};
pub use io::{load, save, ModelCard, VaeError};
pub use model::{Normalizer, Scratch, Vae, VaeConfig};
pub use train::{Losses, TrainConfig, Trainer};
