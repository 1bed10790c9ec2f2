//! `sera run`: closed-loop episodes of one method against arm_1, through `sera-bench`'s
//! runner (the one `sera bench table1` uses: the same scenarios, certificates and
//! records). This file parses arguments, loads the inputs and writes what it is asked to.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use sera_bench::load::Loaded;
use sera_bench::{Experiment, Method, OmniscientSettings, Shard};
use sera_pipeline::episodes::RunRequest;
use sera_pipeline::inputs::InputRequest;
use sera_pipeline::Terminal;
use sera_sensors::UltrasonicModel;
use sera_sim::{Behaviour, Mode};

/// Mode of operation (SPEC.md).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ModeArg {
    /// One target per arm.
    A,
    /// Three targets in sequence.
    B,
}

/// arm_1 behaviour.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum BehaviourArg {
    /// Given targets near arm_2's.
    Scripted,
    /// Random targets in the overlap.
    Random,
    /// Chases arm_2 (per seed: start, re-aim period, aim, speed, delay).
    Adversarial,
    /// Does not move.
    Still,
}

impl From<BehaviourArg> for Behaviour {
    fn from(b: BehaviourArg) -> Self {
        match b {
            BehaviourArg::Scripted => Behaviour::Scripted,
            BehaviourArg::Random => Behaviour::Random,
            BehaviourArg::Adversarial => Behaviour::Adversarial,
            BehaviourArg::Still => Behaviour::Still,
        }
    }
}

/// `sera run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Model directory (for the scene).
    #[arg(long)]
    model: PathBuf,
    /// The roadmaps, networks, sensors and settings.
    #[command(flatten)]
    inputs: InputArgs,
    /// Mode A or B.
    #[arg(long, value_enum, default_value = "a")]
    mode: ModeArg,
    /// arm_1 behaviour.
    #[arg(long, value_enum, default_value = "scripted")]
    behaviour: BehaviourArg,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Episodes (seeds seed, seed+1, …).
    #[arg(long, default_value_t = 1)]
    episodes: u64,
    /// Time limit per arm_2 target (s of simulated time).
    #[arg(long = "time-limit", default_value_t = 20.0)]
    time_limit: f64,
    /// Planner of arm_2: `sera` (the latent roadmap), `drrt` (the Dynamic RRT* baseline,
    /// same sensors and governor), `mpnet` (the MPNet baseline, with `--mpnet`),
    /// `sera-joint` (SERA on a joint-space roadmap of the latent roadmap's size), `oracle`
    /// (SERA told arm_1's true link boxes: an ablation, labelled as such) or `omniscient`
    /// (the bound that knows arm_1's whole motion and plays its certificate).
    #[arg(long, value_enum, default_value = "sera")]
    method: Method,
    /// Ignore the sensors (blind ablation).
    #[arg(long)]
    blind: bool,
    /// Do not certify the scenarios (no omniscient planning; `certified` is then null).
    #[arg(long)]
    no_certify: bool,
    /// Write each episode's trace (JSON + CSV), plots and `summary.json` here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Plots for the first this many episodes (with `--out`).
    #[arg(long, default_value_t = 4)]
    plots: u64,
    /// Worker threads (episodes run in parallel; default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
}

/// What the sensed methods run with, read the same way by `sera run` and `sera bench
/// table1`.
#[derive(Debug, Clone, Args)]
pub struct InputArgs {
    /// Graph directory (SERA's latent roadmap, from `sera build-graph`); needed by the
    /// roadmap methods and the latent plots.
    #[arg(long)]
    pub graph: Option<PathBuf>,
    /// The roadmap `sera` (and `oracle`) plan on, when not `--graph` (which `sera-paper`
    /// keeps): Table 1's sera runs on the 6-D decoded roadmap, `assets/demo/graph-6d`.
    #[arg(long)]
    pub sera_graph: Option<PathBuf>,
    /// MPNet's networks (from `sera train-mpnet`), for the method `mpnet`.
    #[arg(long)]
    pub mpnet: Option<PathBuf>,
    /// Sensors file (from `sera place-sensors`) for every sensed method; default: the
    /// `--layout`.
    #[arg(long)]
    pub sensors: Option<PathBuf>,
    /// Sensor layout when no `--sensors` file is given: `faces` (one per face of arm_2's
    /// link boxes, 42), `faces-zones` (a 4 × 4 multi-zone time-of-flight package on every
    /// face, 672 zones; with `--sensor-model tof-zones`), `grid3` (a 3 × 3 grid on every face,
    /// 378), `grid2` (2 × 2, 168).
    #[arg(long, default_value = "faces")]
    pub layout: String,
    /// What each sensor is: the paper's ultrasonic sensor (15° cone, 20 Hz, σ 3 mm), a
    /// time-of-flight one (25° field, 4 cm – 4 m, 30 Hz, σ 5 mm), or one zone of a 4 × 4
    /// multi-zone package (VL53L8CX-class: a 17° cone per zone, 2 cm – 4 m, 60 Hz).
    #[arg(long, value_enum, default_value = "ultrasonic")]
    pub sensor_model: SensorModelArg,
    /// Controller settings: a JSON file holding an object with any of `SeraSettings`'
    /// fields (the separation model in it applies to every sensed method).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// sera's changes to the paper's controller to turn on or off.
    #[command(flatten)]
    pub features: FeatureArgs,
    /// How `sera` and `sera-joint` learn of arm_1: `sensors` (the paper's: only arm_2's
    /// proximity sensors), `joint-states` (arm_1's joint states as messages, as in a cell
    /// whose two controllers share a network: see `--joint-states-delay` and
    /// `--joint-states-rate`) or `oracle` (arm_1's true configuration every step: an
    /// ablation, the method `oracle`).
    #[arg(long, value_enum, default_value = "sensors")]
    pub perception: PerceptionArg,
    /// With `--perception joint-states`: how late a message arrives (s).
    #[arg(long, default_value_t = 0.010)]
    pub joint_states_delay: f64,
    /// With `--perception joint-states`: messages per second (Hz).
    #[arg(long, default_value_t = 100.0)]
    pub joint_states_rate: f64,
}

/// `--perception`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PerceptionArg {
    /// Only arm_2's proximity sensors (the paper's).
    Sensors,
    /// arm_1's joint states, delayed and paced.
    JointStates,
    /// arm_1's true configuration at every step (an ablation).
    Oracle,
}

impl InputArgs {
    /// The perception `--perception` and its options name.
    ///
    /// # Errors
    /// A rate that is not a positive finite number.
    pub fn perception(&self) -> Result<sera_sim::PerceptionKind> {
        Ok(match self.perception {
            PerceptionArg::Sensors => sera_sim::PerceptionKind::Sensors,
            PerceptionArg::Oracle => sera_sim::PerceptionKind::Oracle,
            PerceptionArg::JointStates => {
                let r = self.joint_states_rate;
                if !(r.is_finite() && r >= 1.0) {
                    anyhow::bail!("--joint-states-rate {r}: must be at least 1 Hz");
                }
                sera_sim::PerceptionKind::JointStates {
                    delay_s: self.joint_states_delay,
                    period_s: 1.0 / r,
                }
            }
        })
    }
}

impl InputArgs {
    /// Loads what `methods` need for the model in `model` ([`sera_pipeline::inputs::load`]).
    ///
    /// # Errors
    /// A file that cannot be read, an input a method needs that is not given, or an
    /// unknown feature.
    pub fn load(&self, model: &std::path::Path, methods: &[Method], seed: u64) -> Result<Loaded> {
        let req = InputRequest {
            model: model.to_path_buf(),
            graph: self.graph.clone(),
            sera_graph: self.sera_graph.clone(),
            mpnet: self.mpnet.clone(),
            sensors: self.sensors.clone(),
            layout: self.layout.clone(),
            sensor: self.sensor_model.sensor(),
            settings: self.settings.clone(),
            features: (self.features.with.clone(), self.features.without.clone()),
            perception: self.perception()?,
        };
        Ok(sera_pipeline::inputs::load(
            &req,
            methods,
            seed,
            &Terminal::default(),
        )?)
    }
}

/// `--with` / `--without`: sera's flags ([`SeraSettings::FLAGS`]) to turn on or off (shared by
/// `sera run` and `sera bench table1`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct FeatureArgs {
    /// Turn off some of sera's changes to the paper's controller (an ablation),
    /// comma-separated: memory, directional, unseen, prediction, shortcut, unstick, estimate
    /// (memory, directional and unseen are perception and governor, shared by every sensed
    /// method but sera-paper; prediction, shortcut and unstick are sera's controller's, so
    /// sera, oracle and sera-joint; estimate, sera's on the sensors: a particle filter of
    /// arm_1 whose mean, while it pins every link down, is planned against as a known arm in
    /// place of the echo points). On by default: all but unseen and estimate.
    #[arg(long, value_delimiter = ',')]
    pub without: Vec<String>,
    /// Turn on some that sera leaves off (same names as `--without`).
    #[arg(long, value_delimiter = ',')]
    pub with: Vec<String>,
}

/// `--sensor-model`: the kind of range sensor on arm_2's sites.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SensorModelArg {
    /// The paper's ultrasonic sensor (sera_sensors::UltrasonicModel).
    Ultrasonic,
    /// A time-of-flight sensor (sera_sensors::TofModel).
    Tof,
    /// One zone of a 4 × 4 multi-zone time-of-flight package (sera_sensors::multizone;
    /// with `--layout faces-zones`).
    TofZones,
}

impl SensorModelArg {
    /// The sensor model, with its default parameters.
    pub fn sensor(self) -> sera_sensors::Sensor {
        match self {
            Self::Ultrasonic => std::sync::Arc::new(UltrasonicModel::default()),
            Self::Tof => std::sync::Arc::new(sera_sensors::TofModel::default()),
            Self::TofZones => std::sync::Arc::new(sera_sensors::multizone::zone_model(4)),
        }
    }
}

/// `sera run`.
pub fn run(a: &RunArgs) -> Result<()> {
    let mut loaded = a.inputs.load(&a.model, &[a.method], a.seed)?;
    loaded.settings.separation.blind |= a.blind;
    let req = RunRequest {
        loaded: &loaded,
        exp: Experiment {
            methods: vec![a.method],
            modes: vec![match a.mode {
                ModeArg::A => Mode::A,
                ModeArg::B => Mode::B,
            }],
            behaviours: vec![Behaviour::from(a.behaviour)],
            first_seed: a.seed,
            trials: a.episodes,
            time_limit_s: a.time_limit,
            certify: !a.no_certify,
            omniscient: OmniscientSettings::default(),
            log_every: 10,
            faults: sera_sim::SensorFaults::None,
            shard: Shard::ALL,
        },
        out: a.out.clone(),
        plots: a.plots,
        threads: a.threads,
    };
    let ran = sera_pipeline::episodes::run(&req, &Terminal::default())?;
    if a.json {
        return crate::input::print_json(&ran.summary);
    }
    println!("{ran}");
    Ok(())
}
