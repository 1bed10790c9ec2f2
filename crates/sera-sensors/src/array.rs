//! A set of sensors read at their update period, with noise and faults.
//!
//! [`SensorArray::poll`] is called at every simulator step; a sensor whose period has
//! elapsed produces a [`Reading`] stamped with its time of validity. Noise and faults draw
//! from the array's own seeded RNG, so a run is reproducible.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use sera_scene::QueryContext;
use serde::{Deserialize, Serialize};

use crate::sensor::Sensor;
use crate::sensor::{Echo, TargetFilter};
use crate::site::SensorSite;

/// Faults of one sensor, for reliability tests. `Default` = a healthy sensor.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Faults {
    /// Probability that a reading is lost (reported as [`Status::Dropout`]).
    pub dropout_probability: f64,
    /// From this time on the sensor repeats its last reading ([`Status::Stuck`]).
    pub stuck_from_s: Option<f64>,
    /// A window `[from_s, to_s)` during which the noise is `sigma_m` instead.
    pub noise_burst: Option<NoiseBurst>,
    /// A stuck sensor that gives no sign of it: its repeated value comes as an ordinary
    /// reading ([`Status::Echo`], or [`Status::NoEcho`] when it had none), not as
    /// [`Status::Stuck`] — the fault a controller has to catch by itself.
    pub stuck_silent: bool,
    /// The sensor reads this many times more slowly than its model's period says (the
    /// controller, which plans with the model's period, is not told); `None` = 1.
    pub period_factor: Option<f64>,
}

/// A noise burst.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseBurst {
    /// Start (s).
    pub from_s: f64,
    /// End (s).
    pub to_s: f64,
    /// Noise during the burst (m).
    pub sigma_m: f64,
}

/// What kind of reading a sensor produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// A valid echo; `range_m` is set.
    Echo,
    /// Nothing in range.
    NoEcho,
    /// Something inside the blind zone (nearer than the minimum range): no valid range.
    BelowMinRange,
    /// The reading was lost.
    Dropout,
    /// A stuck sensor repeating its last value (`range_m` is that value, if any).
    Stuck,
}

/// One reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    /// Index of the sensor in the array.
    pub sensor: usize,
    /// Time of validity (s).
    pub time_s: f64,
    /// Measured range (m), when the status carries one.
    pub range_m: Option<f64>,
    /// What happened.
    pub status: Status,
}

/// Sensors with their model, faults, timing and RNG.
#[derive(Debug, Clone)]
pub struct SensorArray {
    /// The sites.
    pub sites: Vec<SensorSite>,
    /// The model shared by all sensors.
    pub model: Sensor,
    /// Which bodies the sensors hear.
    pub filter: TargetFilter,
    /// Faults per sensor (same length as `sites`).
    pub faults: Vec<Faults>,
    next_due_s: Vec<f64>,
    last: Vec<Option<f64>>,
    /// The scene body each sensor's last reading came from (ground truth, for reports).
    heard: Vec<Option<usize>>,
    bundle: Vec<Vector3<f64>>,
    rng: ChaCha8Rng,
}

impl SensorArray {
    /// An array of healthy sensors, all due at t = 0.
    pub fn new(sites: Vec<SensorSite>, model: Sensor, seed: u64) -> Self {
        let n = sites.len();
        let bundle = model.bundle();
        Self {
            sites,
            model,
            filter: TargetFilter::ALL,
            faults: vec![Faults::default(); n],
            next_due_s: vec![0.0; n],
            last: vec![None; n],
            heard: vec![None; n],
            bundle,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Reads every sensor now, regardless of its period (appends to `out`).
    pub fn read_all(&mut self, t_s: f64, ctx: &QueryContext, out: &mut Vec<Reading>) {
        for i in 0..self.sites.len() {
            out.push(self.read_one(i, t_s, ctx));
        }
    }

    /// Reads the sensors whose period has elapsed at `t_s` (appends to `out`). The caller
    /// must have set the context to the configuration at `t_s`.
    pub fn poll(&mut self, t_s: f64, ctx: &QueryContext, out: &mut Vec<Reading>) {
        for i in 0..self.sites.len() {
            if t_s + 1e-12 >= self.next_due_s[i] {
                let period = self.model.period_s() * self.faults[i].period_factor.unwrap_or(1.0);
                self.next_due_s[i] += period;
                if self.next_due_s[i] <= t_s {
                    self.next_due_s[i] = t_s + period;
                }
                out.push(self.read_one(i, t_s, ctx));
            }
        }
    }

    /// The scene body (index into `Scene::bodies`) that sensor `i`'s last reading echoed
    /// from, or `None` (no echo, a lost or stuck reading). This is the simulator's ground
    /// truth — which part of the other arm a sensor heard, for fault reports — and is never
    /// shown to a controller, which sees only [`Reading`]s.
    pub fn heard_body(&self, i: usize) -> Option<usize> {
        self.heard.get(i).copied().flatten()
    }

    fn read_one(&mut self, i: usize, t_s: f64, ctx: &QueryContext) -> Reading {
        self.heard[i] = None;
        let faults = &self.faults[i];
        let reading = |range_m, status| Reading {
            sensor: i,
            time_s: t_s,
            range_m,
            status,
        };
        if faults.stuck_from_s.is_some_and(|t| t_s >= t) {
            let status = match (faults.stuck_silent, self.last[i]) {
                (false, _) => Status::Stuck,
                (true, Some(_)) => Status::Echo,
                (true, None) => Status::NoEcho,
            };
            return reading(self.last[i], status);
        }
        if faults.dropout_probability > 0.0 && self.rng.random::<f64>() < faults.dropout_probability
        {
            return reading(None, Status::Dropout);
        }
        let sigma = match &faults.noise_burst {
            Some(b) if t_s >= b.from_s && t_s < b.to_s => b.sigma_m,
            _ => self.model.noise_sigma_m(),
        };
        let (echo, body) = self
            .model
            .echo_body(ctx, &self.sites[i], self.filter, &self.bundle);
        let r = match echo {
            Echo::Range(d) => {
                let noisy = match Normal::new(0.0, sigma) {
                    Ok(n) if sigma > 0.0 => d + n.sample(&mut self.rng),
                    _ => d,
                };
                if noisy > self.model.max_range_m() {
                    reading(None, Status::NoEcho)
                } else {
                    self.heard[i] = body;
                    reading(Some(noisy.max(self.model.min_range_m())), Status::Echo)
                }
            }
            Echo::NoEcho => reading(None, Status::NoEcho),
            Echo::BelowMinRange => {
                self.heard[i] = body;
                reading(None, Status::BelowMinRange)
            }
        };
        self.last[i] = r.range_m;
        r
    }
}
