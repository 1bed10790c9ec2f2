//! What to generate: the settings of a dataset run.

use serde::{Deserialize, Serialize};

use crate::error::{DatasetError, Result};

/// Settings of a dataset run; `Default` = the values sera uses. Recorded in `meta.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatasetSpec {
    /// Samples (rows) in the whole dataset.
    pub samples: u64,
    /// Seed: the same seed gives the same bytes, whatever the thread count.
    pub seed: u64,
    /// Time between recorded samples along a motion (s), default 0.05 (the sensor period).
    pub sample_period_s: f64,
    /// Joint speed of both arms (rad/s), default 1.0 (SPEC.md execution speed).
    pub joint_speed_rad_s: f64,
    /// Share of motions whose two targets are drawn near one common point of the shared
    /// touch frame, so that the arms meet (default 0.6); the others draw each arm's target
    /// uniformly in its joint space. This is how the share of colliding samples is steered.
    pub conflict_probability: f64,
    /// Largest distance between the two targets of a conflict motion (m), default 0.06.
    pub conflict_spread_m: f64,
    /// Rows per chunk: the unit of parallel work, of `--shard` slices and of Parquet row
    /// groups (default 8192).
    pub chunk_rows: u64,
}

impl Default for DatasetSpec {
    fn default() -> Self {
        Self {
            samples: 100_000,
            seed: 0,
            sample_period_s: 0.05,
            joint_speed_rad_s: 1.0,
            conflict_probability: 0.6,
            conflict_spread_m: 0.06,
            chunk_rows: 8192,
        }
    }
}

impl DatasetSpec {
    /// Checks every field.
    ///
    /// # Errors
    /// [`DatasetError::Setting`] naming the field and value.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, value: String, message: &str| {
            Err(DatasetError::Setting {
                field,
                value,
                message: message.to_owned(),
            })
        };
        if self.samples == 0 {
            return bad("samples", "0".into(), "must be at least 1");
        }
        if !(1e-4..=10.0).contains(&self.sample_period_s) {
            return bad(
                "sample_period_s",
                format!("{:?}", self.sample_period_s),
                "must be within [1e-4, 10] s",
            );
        }
        if !(1e-3..=100.0).contains(&self.joint_speed_rad_s) {
            return bad(
                "joint_speed_rad_s",
                format!("{:?}", self.joint_speed_rad_s),
                "must be within [1e-3, 100] rad/s",
            );
        }
        if !(0.0..=1.0).contains(&self.conflict_probability) {
            return bad(
                "conflict_probability",
                self.conflict_probability.to_string(),
                "must be within [0, 1]",
            );
        }
        if !(self.conflict_spread_m.is_finite() && self.conflict_spread_m >= 0.0) {
            return bad(
                "conflict_spread_m",
                self.conflict_spread_m.to_string(),
                "must be ≥ 0",
            );
        }
        if self.chunk_rows == 0 {
            return bad("chunk_rows", "0".into(), "must be at least 1");
        }
        // A limit of what a run can hold (1e12 rows is ~100 TB of Parquet), so that the
        // chunk and row arithmetic never nears u64's range and no loop over chunks is endless.
        if self.samples > 1_000_000_000_000 {
            return bad("samples", self.samples.to_string(), "must be at most 10^12");
        }
        if self.chunk_rows > 100_000_000 {
            return bad(
                "chunk_rows",
                self.chunk_rows.to_string(),
                "must be at most 10^8 (one chunk is held in memory)",
            );
        }
        Ok(())
    }

    /// Number of chunks of the whole dataset.
    pub fn chunks(&self) -> u64 {
        self.samples.div_ceil(self.chunk_rows)
    }

    /// Rows of chunk `k` (the last one may be shorter).
    pub fn chunk_len(&self, k: u64) -> u64 {
        (self.samples - k * self.chunk_rows).min(self.chunk_rows)
    }
}
