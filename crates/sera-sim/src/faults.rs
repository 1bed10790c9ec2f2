//! Sensor faults for reliability campaigns: a named condition of the whole sensor array,
//! expanded per episode (seeded by the scenario, the same for every method) into each
//! sensor's [`Faults`].
//!
//! Dropouts and noise bursts are what the array reports as such (a lost reading carries its
//! status; a burst is noise); the stuck sensor and the slow period are *silent*: the
//! controller is never told, and must do without knowing.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_sensors::{Faults, NoiseBurst};
use serde::{Deserialize, Serialize};

/// A fault condition of arm_2's sensor array.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum SensorFaults {
    /// Healthy sensors.
    #[default]
    None,
    /// Every sensor loses each reading with this probability.
    Dropout {
        /// Probability per reading.
        probability: f64,
    },
    /// One sensor (drawn per episode) sticks at its last value from a time drawn in
    /// 0.5–3 s, silently.
    Stuck,
    /// Every sensor's noise is `sigma_m` for `duration_s`, from a time drawn in 0.5–4 s.
    NoiseBurst {
        /// Noise during the burst (m).
        sigma_m: f64,
        /// How long it lasts (s).
        duration_s: f64,
    },
    /// Every sensor reads `factor` times more slowly than its model says, silently.
    SlowPeriod {
        /// Period multiplier.
        factor: f64,
    },
}

impl SensorFaults {
    /// The campaign of `sera bench faults`: healthy, 10 % and 30 % dropouts, one stuck
    /// sensor, 30 mm noise bursts of 2 s, and a period twice as long.
    pub const CAMPAIGN: [SensorFaults; 6] = [
        SensorFaults::None,
        SensorFaults::Dropout { probability: 0.1 },
        SensorFaults::Dropout { probability: 0.3 },
        SensorFaults::Stuck,
        SensorFaults::NoiseBurst {
            sigma_m: 0.03,
            duration_s: 2.0,
        },
        SensorFaults::SlowPeriod { factor: 2.0 },
    ];

    /// `true` for healthy sensors.
    pub fn is_none(&self) -> bool {
        *self == SensorFaults::None
    }

    /// A short name for tables ("dropout 30%", "one stuck sensor", …).
    pub fn name(&self) -> String {
        match *self {
            SensorFaults::None => "healthy".into(),
            SensorFaults::Dropout { probability } => format!("dropout {:.0}%", 100.0 * probability),
            SensorFaults::Stuck => "one stuck sensor (silent)".into(),
            SensorFaults::NoiseBurst {
                sigma_m,
                duration_s,
            } => format!("noise burst {:.0} mm for {duration_s} s", 1e3 * sigma_m),
            SensorFaults::SlowPeriod { factor } => format!("period x{factor} (silent)"),
        }
    }

    /// Checks the numbers.
    ///
    /// # Errors
    /// The field, its value and the allowed range.
    pub fn validate(&self) -> Result<(), String> {
        let bad = |field: &str, value: f64, allowed: &str| {
            Err(format!(
                "sensor faults: {field} = {value}: must be {allowed}"
            ))
        };
        match *self {
            SensorFaults::Dropout { probability: p } if !(0.0..=1.0).contains(&p) => {
                bad("probability", p, "in [0, 1]")
            }
            SensorFaults::NoiseBurst { sigma_m, .. } if !(0.0..=1.0).contains(&sigma_m) => {
                bad("sigma_m", sigma_m, "in [0, 1] m")
            }
            SensorFaults::NoiseBurst { duration_s, .. }
                if !(duration_s.is_finite() && duration_s >= 0.0) =>
            {
                bad("duration_s", duration_s, "finite and >= 0 s")
            }
            SensorFaults::SlowPeriod { factor }
                if !(factor.is_finite() && (1.0..=100.0).contains(&factor)) =>
            {
                bad("factor", factor, "in [1, 100]")
            }
            _ => Ok(()),
        }
    }

    /// Each of `sensors` sensors' faults in the episode of `seed` (empty when healthy).
    pub fn for_episode(&self, sensors: usize, seed: u64) -> Vec<Faults> {
        if self.is_none() || sensors == 0 {
            return Vec::new();
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xfa17_5e25);
        let mut all = vec![Faults::default(); sensors];
        match *self {
            SensorFaults::None => {}
            SensorFaults::Dropout { probability } => {
                all.iter_mut()
                    .for_each(|f| f.dropout_probability = probability);
            }
            SensorFaults::Stuck => {
                let i = rng.random_range(0..sensors);
                all[i].stuck_from_s = Some(rng.random_range(0.5..3.0));
                all[i].stuck_silent = true;
            }
            SensorFaults::NoiseBurst {
                sigma_m,
                duration_s,
            } => {
                let from_s = rng.random_range(0.5..4.0);
                for f in &mut all {
                    f.noise_burst = Some(NoiseBurst {
                        from_s,
                        to_s: from_s + duration_s,
                        sigma_m,
                    });
                }
            }
            SensorFaults::SlowPeriod { factor } => {
                all.iter_mut().for_each(|f| f.period_factor = Some(factor));
            }
        }
        all
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_condition_expands_to_what_its_name_says_and_repeats_for_a_seed() {
        assert!(SensorFaults::None.for_episode(42, 3).is_empty());
        for c in SensorFaults::CAMPAIGN {
            assert!(c.validate().is_ok(), "{c:?}");
            assert_eq!(c.for_episode(42, 3), c.for_episode(42, 3), "{c:?}");
        }
        let d = SensorFaults::Dropout { probability: 0.3 }.for_episode(42, 3);
        assert!(d.len() == 42 && d.iter().all(|f| f.dropout_probability == 0.3));
        let s = SensorFaults::Stuck.for_episode(42, 3);
        let stuck: Vec<&Faults> = s.iter().filter(|f| f.stuck_from_s.is_some()).collect();
        assert_eq!(stuck.len(), 1, "one stuck sensor");
        assert!(stuck[0].stuck_silent);
        let t = stuck[0].stuck_from_s.unwrap_or(0.0);
        assert!((0.5..3.0).contains(&t));
        // Another seed, another sensor or time (the same for every method of one seed).
        assert!((0..20).any(|seed| SensorFaults::Stuck.for_episode(42, seed) != s));
        let b = SensorFaults::NoiseBurst {
            sigma_m: 0.03,
            duration_s: 2.0,
        }
        .for_episode(5, 9);
        let w = b[0].noise_burst.clone().unwrap();
        assert!(b.iter().all(|f| f.noise_burst.as_ref() == Some(&w)));
        assert!((w.to_s - w.from_s - 2.0).abs() < 1e-12 && w.sigma_m == 0.03);
        let p = SensorFaults::SlowPeriod { factor: 2.0 }.for_episode(5, 9);
        assert!(p.iter().all(|f| f.period_factor == Some(2.0)));
        assert!(SensorFaults::Dropout { probability: 1.5 }
            .validate()
            .is_err());
        assert!(SensorFaults::SlowPeriod { factor: 0.5 }
            .validate()
            .unwrap_err()
            .contains("factor"));
    }
}
