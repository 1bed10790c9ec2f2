//! # sera-plot: sera's figures
//!
//! The last library step before the command line: PNG figures of what the other steps
//! produce, for a person who would rather look than read — where collisions land on arm_2's
//! faces and where the sensors go ([`placement`]), the latent manifold and the roadmap on
//! it ([`latent`]), an episode's clearance and path ([`episode`], [`latent::episode`]),
//! Table 1 ([`table1`]), the estimate of arm_1 over an episode ([`perception`]); and the self-contained HTML page they are shown in, with a 3-D
//! replay of episodes ([`report`]). Every figure is drawn through [`chart`]: one white bitmap
//! ([`chart::figure`]), one frame of margins, caption and axes ([`chart::Frame`]).
//!
//! Text needs a TrueType font; sera uses the system's DejaVu Sans (Debian package
//! `fonts-dejavu-core`) or the file named by `SERA_FONT` ([`chart::ensure_font`]).

pub mod chart;
pub mod episode;
pub mod latent;
pub mod perception;
pub mod placement;
pub mod report;
pub mod table1;

pub use chart::{ensure_font, Frame, PlotError, Png};
