//! The episode runner: every method on the same seeded scenarios, in parallel, each
//! scenario drawn and certified once, whatever methods run on it.
//!
//! An [`Experiment`] names the methods, modes, arm_1 behaviours, seeds and time limit, and
//! optionally a [`Shard`] of it. [`run`] draws every scenario of the shard
//! (`sera_sim::generate`), certifies it with the omniscient planner (once, before and
//! independently of any method), then runs every method on it and returns one [`Episode`]
//! record each, in the experiment's canonical order (method, mode, behaviour, seed), so
//! that the same experiment gives the same records in the same order on one machine or
//! spread over many.

use rayon::prelude::*;
use sera_sim::SensorFaults;
use serde::{Deserialize, Serialize};

use sera_scene::Scene;
use sera_sim::{
    generate, run_episode, Adversary, Behaviour, Contact, EpisodeResult, Fault, Mode, Outcome,
    Scenario,
};

use crate::method::{Inputs, Method};
use crate::omniscient::{certify, Certificate, OmniscientSettings, SpaceTimeMap};
use crate::BenchError;

/// The `index`-th of `count` slices of an experiment's scenarios (round robin, so every
/// slice gets a share of each mode and behaviour).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which slice (0-based).
    pub index: u32,
    /// Of how many.
    pub count: u32,
}

impl Shard {
    /// The whole experiment.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/n` (0 ≤ i < n).
    ///
    /// # Errors
    /// [`BenchError::Invalid`] naming the text.
    pub fn parse(text: &str) -> Result<Self, BenchError> {
        let bad = || {
            BenchError::Invalid(format!(
                "--shard {text}: expected i/n with 0 <= i < n, e.g. 0/4"
            ))
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What to run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Experiment {
    /// Methods, in table order.
    pub methods: Vec<Method>,
    /// Modes.
    pub modes: Vec<Mode>,
    /// arm_1 behaviours.
    pub behaviours: Vec<Behaviour>,
    /// The first seed; the seeds are `first_seed .. first_seed + trials`, the same for every
    /// method, mode and behaviour.
    pub first_seed: u64,
    /// Seeds per mode and behaviour.
    pub trials: u64,
    /// Time limit per arm_2 target (s).
    pub time_limit_s: f64,
    /// Certify every scenario (the omniscient planner), whether or not `omniscient` runs.
    pub certify: bool,
    /// The omniscient planner's settings.
    pub omniscient: OmniscientSettings,
    /// Log every this many simulator steps in traces.
    pub log_every: usize,
    /// The slice of the scenarios to run.
    pub shard: Shard,
    /// arm_2's sensor faults (healthy by default; `sera bench faults` runs the others).
    #[serde(default, skip_serializing_if = "SensorFaults::is_none")]
    pub faults: SensorFaults,
}

/// One scenario of an experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ScenarioKey {
    /// Mode.
    pub mode: Mode,
    /// arm_1 behaviour.
    pub behaviour: Behaviour,
    /// Seed.
    pub seed: u64,
}

impl Experiment {
    /// Table 1's protocol (SPEC.md): `methods` on modes A and B of `behaviours`, seeds
    /// `first_seed ..` (`trials` per mode and behaviour), every scenario certified, healthy
    /// sensors, the whole range of seeds — what `sera bench table1`, `sera bench faults` and
    /// `sera.table1` run.
    pub fn table1(
        methods: Vec<Method>,
        behaviours: Vec<Behaviour>,
        first_seed: u64,
        trials: u64,
        time_limit_s: f64,
    ) -> Self {
        Self {
            methods,
            modes: vec![Mode::A, Mode::B],
            behaviours,
            first_seed,
            trials,
            time_limit_s,
            certify: true,
            omniscient: OmniscientSettings::default(),
            log_every: 10,
            shard: Shard::ALL,
            faults: SensorFaults::None,
        }
    }

    /// Checks what can be checked before anything runs: a positive, finite time limit, at
    /// least one method, mode, behaviour and trial, and seeds `first_seed .. first_seed +
    /// trials` that fit in a u64.
    ///
    /// # Errors
    /// [`BenchError::Invalid`] naming the setting and its value.
    pub fn validate(&self) -> Result<(), BenchError> {
        let bad = |m: String| Err(BenchError::Invalid(m));
        if !(self.time_limit_s.is_finite() && self.time_limit_s > 0.0) {
            return bad(format!(
                "time limit {} s: must be a positive number of seconds",
                self.time_limit_s
            ));
        }
        if self.trials == 0 {
            return bad(
                "0 trials (episodes per mode and behaviour): nothing to run; give at least 1"
                    .into(),
            );
        }
        if self.first_seed.checked_add(self.trials).is_none() {
            return bad(format!(
                "seeds {} .. {} + {}: past the largest seed, {}",
                self.first_seed,
                self.first_seed,
                self.trials,
                u64::MAX
            ));
        }
        if self.methods.is_empty() || self.modes.is_empty() || self.behaviours.is_empty() {
            return bad("no method, mode or arm_1 behaviour to run".into());
        }
        // Every episode's record is held in memory: a bound that a typo cannot pass.
        let episodes = (self.methods.len() * self.modes.len() * self.behaviours.len()) as u128
            * u128::from(self.trials);
        if episodes > 10_000_000 {
            return bad(format!(
                "{} trials x {} methods x {} modes x {} behaviours = {episodes} episodes: at most 10^7 in one run (use --shard)",
                self.trials,
                self.methods.len(),
                self.modes.len(),
                self.behaviours.len()
            ));
        }
        if self.shard.count == 0 || self.shard.index >= self.shard.count {
            return bad(format!(
                "shard {}: expected i/n with 0 <= i < n",
                self.shard
            ));
        }
        self.faults.validate().map_err(BenchError::Invalid)
    }

    /// Every scenario of the experiment, in canonical order (mode, behaviour, seed).
    pub fn all_scenarios(&self) -> Vec<ScenarioKey> {
        let mut out = Vec::new();
        for &mode in &self.modes {
            for &behaviour in &self.behaviours {
                for seed in self.first_seed..self.first_seed + self.trials {
                    out.push(ScenarioKey {
                        mode,
                        behaviour,
                        seed,
                    });
                }
            }
        }
        out
    }

    /// This shard's scenarios.
    pub fn scenarios(&self) -> Vec<ScenarioKey> {
        let n = u64::from(self.shard.count.max(1));
        self.all_scenarios()
            .into_iter()
            .enumerate()
            .filter(|(i, _)| *i as u64 % n == u64::from(self.shard.index))
            .map(|(_, k)| k)
            .collect()
    }

    /// The canonical position of a record: method, mode, behaviour (in the experiment's
    /// order), seed. Records sorted by it are the order a single run writes.
    pub fn order(&self, e: &Episode) -> (usize, usize, usize, u64) {
        (
            self.methods
                .iter()
                .position(|&m| m == e.method)
                .unwrap_or(usize::MAX),
            self.modes
                .iter()
                .position(|&m| m == e.mode)
                .unwrap_or(usize::MAX),
            self.behaviours
                .iter()
                .position(|&b| b == e.behaviour)
                .unwrap_or(usize::MAX),
            e.seed,
        )
    }

    /// How many records the whole experiment has (the omniscient bound skips adversarial
    /// episodes).
    pub fn episodes(&self) -> usize {
        self.all_scenarios()
            .iter()
            .map(|k| {
                self.methods
                    .iter()
                    .filter(|m| m.runs_in(k.behaviour))
                    .count()
            })
            .sum()
    }
}

/// One episode's record: what `table1.json` and `sera run`'s summary list, and what
/// outside tools read (`../shared/tools/check_table1.py`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// The method.
    pub method: Method,
    /// Mode `A` or `B`.
    pub mode: Mode,
    /// arm_1's behaviour.
    pub behaviour: Behaviour,
    /// Seed.
    pub seed: u64,
    /// `success`, `collision` or `timeout`.
    pub outcome: Outcome,
    /// The scenario's certificate: `true` (the omniscient planner found a way through every
    /// target within the time limit), `false` (it found none), `null` (not certifiable:
    /// adversarial; or not computed: `uncertified_why` says which).
    pub certified: Option<bool>,
    /// The certificate's execution time (s).
    pub t_star_s: Option<f64>,
    /// T = compute + execution (s).
    pub t_total_s: f64,
    /// The time limit per target it ran with (s).
    pub time_limit_s: f64,
    /// For collisions: `arm2_moving` or `arm1_into_stopped_arm2`.
    pub fault: Option<Fault>,
    /// Targets reached.
    pub targets_reached: usize,
    /// Targets.
    pub targets: usize,
    /// Compute part of T (s).
    pub compute_s: f64,
    /// Execution part of T (s).
    pub execution_s: f64,
    /// Smallest true arm–arm clearance (m, at logged steps and at a contact).
    #[serde(deserialize_with = "nan_if_null")]
    pub min_clearance_m: f64,
    /// Replans.
    pub replans: usize,
    /// Protective stops.
    pub stops: usize,
    /// Evasive motions.
    pub evasions: usize,
    /// Replanning latencies (µs).
    pub replan_us: Vec<f64>,
    /// The work of its control cycles in the controller's own units (sera's: clearance
    /// queries and swept states; absent: not counted).
    #[serde(default, skip_serializing_if = "sera_sim::CycleWork::is_zero")]
    pub work: sera_sim::CycleWork,
    /// The control cycles' wall-clock durations (absent from records written before they
    /// were measured: zero cycles).
    #[serde(default)]
    pub cycles: sera_sim::CycleTimes,
    /// The contact, for collisions: when, which links, whether the touching link was heard.
    pub contact: Option<Contact>,
    /// Draws of the seed that were redrawn for breaking a rest-clearance rule.
    pub redraws: u32,
    /// The adversary's parameters (adversarial episodes).
    pub adversary: Option<Adversary>,
    /// Why the scenario is not certified.
    pub uncertified_why: Option<String>,
}

/// JSON has no NaN/infinity (serde_json writes null): read null back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl Episode {
    /// The record of `result`, run by `method` on `scenario` with `certificate`.
    pub fn new(
        method: Method,
        scenario: &Scenario,
        certificate: Option<&Certificate>,
        result: &EpisodeResult,
    ) -> Self {
        Self {
            method,
            mode: scenario.mode,
            behaviour: scenario.behaviour,
            seed: scenario.seed,
            outcome: result.outcome,
            certified: certificate.and_then(|c| c.certified),
            t_star_s: certificate.and_then(|c| c.t_star_s),
            t_total_s: result.total_s,
            time_limit_s: scenario.time_limit_per_target_s,
            fault: result.contact.as_ref().map(|c| c.fault),
            targets_reached: result.targets_reached,
            targets: scenario.arm2_targets.len(),
            compute_s: result.compute_s,
            execution_s: result.execution_s,
            min_clearance_m: result.min_clearance_m,
            replans: result.stats.replans,
            stops: result.stats.stops,
            evasions: result.stats.evasions,
            replan_us: result
                .stats
                .replan_ns
                .iter()
                .map(|&ns| ns as f64 / 1e3)
                .collect(),
            work: result.stats.work,
            cycles: result.cycles,
            contact: result.contact.clone(),
            redraws: scenario.redraws,
            adversary: (scenario.behaviour == Behaviour::Adversarial)
                .then(|| scenario.adversary.clone()),
            uncertified_why: match certificate {
                None => Some("not computed".into()),
                Some(c) => c.why.clone(),
            },
        }
    }
}

/// A scenario of the experiment, drawn, with its certificate.
#[derive(Debug, Clone)]
pub struct Drawn {
    /// The scenario (its time limit set).
    pub scenario: Scenario,
    /// Its certificate, when the experiment certifies or the omniscient bound runs.
    pub certificate: Option<Certificate>,
}

/// Progress of a run: `(stage, done, total)`.
pub type ProgressFn<'p> = &'p (dyn Fn(&str, u64, u64) + Sync);
/// Called with every episode as it finishes (e.g. to write its trace).
pub type EpisodeFn<'p> =
    &'p (dyn Fn(&Scenario, &EpisodeResult, &Episode) -> Result<(), BenchError> + Sync);

/// Draws and certifies this shard's scenarios (in parallel, on the current rayon pool).
///
/// # Errors
/// [`BenchError::Invalid`] when a seed gives no scenario, or the omniscient planner's
/// roadmap cannot be built.
pub fn draw(
    scene: &Scene,
    exp: &Experiment,
    progress: ProgressFn,
) -> Result<Vec<Drawn>, BenchError> {
    exp.validate()?;
    let keys = exp.scenarios();
    let certify_all = exp.certify || exp.methods.contains(&Method::Omniscient);
    let map = if certify_all {
        progress("omniscient roadmap", 0, 1);
        let m = SpaceTimeMap::build(scene, &exp.omniscient)?;
        progress("omniscient roadmap", 1, 1);
        Some(m)
    } else {
        None
    };
    let done = std::sync::atomic::AtomicU64::new(0);
    let total = keys.len() as u64;
    keys.par_iter()
        .map(|k| {
            let mut scenario = generate(scene, k.seed, k.mode, k.behaviour);
            if scenario.arm2_targets.is_empty() {
                return Err(BenchError::Invalid(format!(
                    "seed {} (mode {:?}, {:?}): no scenario could be drawn",
                    k.seed, k.mode, k.behaviour
                )));
            }
            scenario.time_limit_per_target_s = exp.time_limit_s;
            let certificate = map
                .as_ref()
                .map(|m| certify(scene, m, &scenario, &exp.omniscient));
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress("scenarios drawn and certified", n, total);
            Ok(Drawn {
                scenario,
                certificate,
            })
        })
        .collect()
}

/// Runs every method of `exp` on this shard's scenarios (in parallel, on the current
/// rayon pool); the records in canonical order.
///
/// # Errors
/// A method that cannot be built (a missing input), a scenario that cannot be drawn, or
/// what `on_episode` returns.
pub fn run(
    inputs: &Inputs,
    exp: &Experiment,
    progress: ProgressFn,
    on_episode: EpisodeFn,
) -> Result<Vec<Episode>, BenchError> {
    // `draw` validates the experiment before anything runs.
    let drawn = draw(inputs.scene, exp, progress)?;
    run_drawn(inputs, exp, drawn, progress, on_episode)
}

/// [`run`] on scenarios already drawn and certified by [`draw`] (for several runs of the
/// same scenarios, e.g. one per sensor-fault condition); `exp.faults` is applied to them.
///
/// # Errors
/// As [`run`].
pub fn run_drawn(
    inputs: &Inputs,
    exp: &Experiment,
    mut drawn: Vec<Drawn>,
    progress: ProgressFn,
    on_episode: EpisodeFn,
) -> Result<Vec<Episode>, BenchError> {
    exp.validate()?;
    for d in &mut drawn {
        d.scenario.sensor_faults = exp.faults.for_episode(inputs.sites.len(), d.scenario.seed);
    }
    let jobs: Vec<(Method, usize)> = exp
        .methods
        .iter()
        .flat_map(|&m| {
            drawn
                .iter()
                .enumerate()
                .filter(move |(_, d)| m.runs_in(d.scenario.behaviour))
                .map(move |(i, _)| (m, i))
        })
        .collect();
    let done = std::sync::atomic::AtomicU64::new(0);
    let total = jobs.len() as u64;
    let mut episodes: Vec<Episode> = jobs
        .par_iter()
        .map(|&(method, i)| {
            let d = &drawn[i];
            let mut c = inputs.controller(method, d.scenario.seed, d.certificate.as_ref())?;
            let r = run_episode(
                inputs.scene,
                &d.scenario,
                inputs.sites,
                inputs.model,
                c.as_mut(),
                exp.log_every,
            );
            let e = Episode::new(method, &d.scenario, d.certificate.as_ref(), &r);
            on_episode(&d.scenario, &r, &e)?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress("episodes", n, total);
            Ok(e)
        })
        .collect::<Result<_, BenchError>>()?;
    episodes.sort_by_key(|e| exp.order(e));
    Ok(episodes)
}
