//! `sera bench perception`: the estimate of arm_1 ([`Arm1Estimator`]) measured alone, against
//! the simulator's truth. A method drives arm_2 through drawn episodes as in Table 1; beside
//! it, fed the same readings and nothing else, the estimator runs, and every set of
//! readings it takes in is scored against where arm_1 truly was: per link, the position
//! error of the estimate's mean, **containment** (the true link inside the estimated
//! volume: the safety figure, SPEC "Perception"), and how far the volume reaches (its
//! excess). The estimate does not steer arm_2 here; what it would buy in closed loop is
//! Table 1's to say once a controller reads it.

use rayon::prelude::*;
use sera_scene::{Scene, OTHER};
use sera_sim::estimate::{link_errors, score};
use sera_sim::{
    run_episode, Arm1Estimator, Controller, ControllerStats, EstimatorSettings, Observation,
    Outcome, PerceptionKind, Telemetry,
};
use serde::{Deserialize, Serialize};

use crate::runner::{Drawn, ProgressFn};
use crate::{BenchError, Inputs, Method};

/// Steps nearer than this (true arm–arm clearance, m) are the ones containment is reported
/// over (SPEC: 0.5 m).
pub const NEAR_M: f64 = 0.5;
/// "Heard lately": an echo of arm_1 within this long (s) before a scored update.
pub const HEARD_WINDOW_S: f64 = 0.5;

/// One scored update.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Scored {
    /// Episode index (in the drawn order).
    pub episode: usize,
    /// Its seed, mode and arm_1 behaviour.
    pub seed: u64,
    /// See `seed`.
    pub mode: sera_sim::Mode,
    /// See `seed`.
    pub behaviour: sera_sim::Behaviour,
    /// Simulated time (s).
    pub t_s: f64,
    /// True arm–arm clearance (m).
    pub clearance_m: f64,
    /// An echo of arm_1 within [`HEARD_WINDOW_S`].
    pub heard: bool,
    /// Every link of arm_1 inside the estimated volume.
    pub contained: bool,
    /// Per link (arm_1's bodies' links in order): contained, error (m), reach (m).
    pub links: Vec<(bool, f64, f64)>,
    /// Configurations in the volume.
    pub kept: usize,
    /// Per link: the error of the heaviest particle's link origin (m).
    pub best_errors: Vec<f64>,
    /// The estimate stood in for arm_1 as `sera --with estimate` takes it
    /// ([`sera_sim::estimate_worker::estimate_stands_in`]) at this update.
    pub stood_in: bool,
    /// ... and then every link of arm_1 inside what stood in: the mean configuration, every
    /// link grown by the estimate's pad (false when it did not stand in).
    pub stand_in_contained: bool,
    /// The estimate guarded arm_2 as `sera --with estimate` takes it: settled but too
    /// spread to stand in ([`sera_sim::estimate_worker::estimate_settled`]), its mean grown
    /// by the inflation kept clear of beside the echo points.
    pub guarded: bool,
    /// ... and then every link of arm_1 inside that guard (false when it did not guard).
    pub guard_contained: bool,
}

/// Per link of arm_1: the figures over the scored updates.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LinkFigures {
    /// Link name.
    pub link: String,
    /// Share of near updates ([`NEAR_M`]) with the link inside the volume.
    pub containment_near: f64,
    /// Median / p95 position error of the mean estimate's link origin, over the updates
    /// with arm_1 heard lately (m).
    pub error_heard_median_m: f64,
    /// See `error_heard_median_m`.
    pub error_heard_p95_m: f64,
    /// Median position error over every update (m).
    pub error_median_m: f64,
    /// Median position error of the heaviest particle (not the mean), arm_1 heard lately (m).
    pub best_error_heard_median_m: f64,
    /// Median farthest reach of the volume from the true link origin, near updates (m).
    pub reach_near_median_m: f64,
}

/// What `sera bench perception` prints.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PerceptionReport {
    /// The method that drove arm_2.
    pub method: Method,
    /// Episodes run.
    pub episodes: usize,
    /// Episodes per outcome (success, collision, timeout) of the driving method.
    pub outcomes: [usize; 3],
    /// Updates scored (sets of readings taken in).
    pub updates: usize,
    /// Of them, with arm_1 within [`NEAR_M`] of arm_2.
    pub near_updates: usize,
    /// Share of near updates in which every link of arm_1 lay inside the estimated volume.
    pub containment_near: f64,
    /// The same over every update.
    pub containment_all: f64,
    /// arm_1's end link: median / p95 position error whenever arm_1 was heard lately (m).
    pub wrist_error_heard_median_m: f64,
    /// See `wrist_error_heard_median_m`.
    pub wrist_error_heard_p95_m: f64,
    /// The same median for the heaviest particle instead of the mean (m).
    pub wrist_best_error_heard_median_m: f64,
    /// Per link.
    pub links: Vec<LinkFigures>,
    /// Median configurations in the volume, near updates.
    pub kept_near_median: f64,
    /// Share of near updates in which the estimate would stand for arm_1 in
    /// `sera --with estimate` (its mean grown by its pad, planned against as a known arm).
    pub stand_in_share_near: f64,
    /// Of those, the share with every link of arm_1 inside that stand-in: the safety figure of
    /// what closes the loop (the volume's own is `containment_near`).
    pub stand_in_containment_near: f64,
    /// Share of near updates in which the estimate would guard arm_2 instead (settled, too
    /// spread to stand in: its mean grown by the inflation governs beside the echo points).
    #[serde(default)]
    pub guard_share_near: f64,
    /// Of those, the share with every link of arm_1 inside the guard.
    #[serde(default)]
    pub guard_containment_near: f64,
    /// Wall-clock of one update (µs): median and p99.
    pub update_us_median: f64,
    /// See `update_us_median`.
    pub update_us_p99: f64,
    /// Updates after which the estimate was lost (drawn again from the prior).
    pub lost: usize,
    /// The estimator's settings.
    pub settings: EstimatorSettings,
}

/// The estimate at one update.
struct Snap {
    step: usize,
    t: f64,
    heard: bool,
    kept: Vec<Vec<f64>>,
    mean: Vec<f64>,
    growth: Vec<f64>,
    /// The pad the mean would be grown by, when the estimate would stand in for arm_1.
    stand_in: Option<f64>,
    /// The guard's pad (the inflation), when it would guard arm_2 instead.
    guard: Option<f64>,
}

/// A controller that drives arm_2 by `inner` and runs the estimator beside it on the same
/// readings, keeping what it estimated at each update.
struct Watch<'a> {
    inner: Box<dyn Controller + 'a>,
    est: Arm1Estimator,
    step: usize,
    heard_t: f64,
    snaps: Vec<Snap>,
    ns: Vec<u64>,
}

impl Controller for Watch<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn step(&mut self, obs: &Observation) -> Vec<f64> {
        if !obs.readings.is_empty() {
            let t0 = std::time::Instant::now();
            let lost = self.est.stats.lost;
            let heard = self.est.update(obs.t, obs.q, obs.readings);
            self.ns.push(t0.elapsed().as_nanos() as u64);
            if heard > 0 {
                self.heard_t = obs.t;
            }
            let stands = sera_sim::estimate_worker::estimate_stands_in(&self.est, lost);
            let settled = sera_sim::estimate_worker::estimate_settled(&self.est, lost);
            self.snaps.push(Snap {
                step: self.step,
                t: obs.t,
                heard: obs.t - self.heard_t <= HEARD_WINDOW_S,
                kept: self.est.volume(),
                mean: self.est.mean(),
                growth: self.est.growth(),
                stand_in: stands.then(|| self.est.pad()),
                guard: (settled && !stands).then_some(self.est.settings.inflate_m),
            });
        }
        self.step += 1;
        self.inner.step(obs)
    }
    fn stats(&self) -> ControllerStats {
        self.inner.stats()
    }
    fn path(&self) -> Vec<u32> {
        self.inner.path()
    }
    fn obstacles(&self) -> Vec<[f64; 3]> {
        self.inner.obstacles()
    }
    fn perception(&self) -> PerceptionKind {
        self.inner.perception()
    }
    fn telemetry(&self) -> Telemetry {
        self.inner.telemetry()
    }
    fn waited_ns(&self) -> u64 {
        self.inner.waited_ns()
    }
}

/// Runs `method` on every drawn scenario with the estimator beside it (in parallel on the
/// current rayon pool) and scores the estimates: the summary, and every scored update.
///
/// # Errors
/// [`BenchError::Invalid`] when the method cannot be built or drives arm_2 by anything but
/// its sensors (the estimator reads the same readings).
pub fn run(
    inputs: &Inputs,
    drawn: &[Drawn],
    method: Method,
    settings: &EstimatorSettings,
    progress: ProgressFn,
) -> Result<(PerceptionReport, Vec<Scored>), BenchError> {
    let scene = std::sync::Arc::new(inputs.scene.clone());
    let done = std::sync::atomic::AtomicU64::new(0);
    let total = drawn.len() as u64;
    let per: Vec<(Outcome, Vec<Scored>, Vec<u64>, usize)> = drawn
        .par_iter()
        .enumerate()
        .map(|(e, d)| {
            let inner = inputs.controller(method, d.scenario.seed, d.certificate.as_ref())?;
            let est = Arm1Estimator::new(
                scene.clone(),
                inputs.sites.to_vec(),
                inputs.model.clone(),
                EstimatorSettings {
                    seed: d.scenario.seed,
                    ..settings.clone()
                },
            );
            let mut w = Watch {
                inner,
                est,
                step: 0,
                heard_t: f64::NEG_INFINITY,
                snaps: Vec::new(),
                ns: Vec::new(),
            };
            let r = run_episode(
                inputs.scene,
                &d.scenario,
                inputs.sites,
                inputs.model,
                &mut w,
                1,
            );
            let scored = w
                .snaps
                .iter()
                .filter_map(|snap| {
                    let Snap {
                        step,
                        t,
                        heard,
                        kept,
                        mean,
                        growth,
                        stand_in,
                        guard,
                    } = snap;
                    let row = r.trace.get(*step)?;
                    let links = score(&scene, kept, mean, growth, &row.q1, &row.q2);
                    // arm_1 inside the mean, every link grown by `pad`.
                    let holds = |pad: f64| {
                        let pads = vec![pad; growth.len()];
                        score(
                            &scene,
                            std::slice::from_ref(mean),
                            mean,
                            &pads,
                            &row.q1,
                            &row.q2,
                        )
                        .iter()
                        .all(|l| l.contained)
                    };
                    let stand_in_contained = stand_in.is_some_and(holds);
                    let guard_contained = guard.is_some_and(holds);
                    Some(Scored {
                        episode: e,
                        seed: d.scenario.seed,
                        mode: d.scenario.mode,
                        behaviour: d.scenario.behaviour,
                        t_s: *t,
                        clearance_m: row.clearance_m,
                        heard: *heard,
                        contained: links.iter().all(|l| l.contained),
                        links: links
                            .iter()
                            .map(|l| (l.contained, l.error_m, l.reach_m))
                            .collect(),
                        kept: kept.len(),
                        best_errors: kept
                            .first()
                            .map(|b| link_errors(&scene, b, &row.q1, &row.q2))
                            .unwrap_or_default(),
                        stood_in: stand_in.is_some(),
                        stand_in_contained,
                        guarded: guard.is_some(),
                        guard_contained,
                    })
                })
                .collect();
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress("episodes (estimator beside)", n, total);
            Ok((r.outcome, scored, w.ns, w.est.stats.lost))
        })
        .collect::<Result<_, BenchError>>()?;
    let report = summarise(&scene, method, settings, &per);
    Ok((report, per.into_iter().flat_map(|p| p.1).collect()))
}

fn summarise(
    scene: &Scene,
    method: Method,
    settings: &EstimatorSettings,
    per: &[(Outcome, Vec<Scored>, Vec<u64>, usize)],
) -> PerceptionReport {
    let all: Vec<&Scored> = per.iter().flat_map(|p| &p.1).collect();
    let near: Vec<&Scored> = all
        .iter()
        .copied()
        .filter(|s| s.clearance_m <= NEAR_M)
        .collect();
    let share = |v: &[&Scored], f: &dyn Fn(&Scored) -> bool| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().filter(|s| f(s)).count() as f64 / v.len() as f64
        }
    };
    let arm1 = &scene.arms[OTHER];
    let names: Vec<String> = link_names(scene);
    let wrist = names
        .iter()
        .position(|n| *n == arm1.robot.links[arm1.end_link.0].name)
        .unwrap_or(names.len().saturating_sub(1));
    let heard: Vec<&Scored> = all.iter().copied().filter(|s| s.heard).collect();
    let links = names
        .iter()
        .enumerate()
        .map(|(k, name)| LinkFigures {
            link: name.clone(),
            containment_near: share(&near, &|s| s.links.get(k).is_some_and(|l| l.0)),
            error_heard_median_m: quantile(
                heard.iter().filter_map(|s| s.links.get(k).map(|l| l.1)),
                0.5,
            ),
            error_heard_p95_m: quantile(
                heard.iter().filter_map(|s| s.links.get(k).map(|l| l.1)),
                0.95,
            ),
            error_median_m: quantile(all.iter().filter_map(|s| s.links.get(k).map(|l| l.1)), 0.5),
            best_error_heard_median_m: quantile(
                heard.iter().filter_map(|s| s.best_errors.get(k).copied()),
                0.5,
            ),
            reach_near_median_m: quantile(
                near.iter().filter_map(|s| s.links.get(k).map(|l| l.2)),
                0.5,
            ),
        })
        .collect::<Vec<_>>();
    let ns = per.iter().flat_map(|p| p.2.iter().map(|&n| n as f64 / 1e3));
    let ns: Vec<f64> = ns.collect();
    let mut outcomes = [0usize; 3];
    for p in per {
        outcomes[match p.0 {
            Outcome::Success => 0,
            Outcome::Collision => 1,
            Outcome::Timeout => 2,
        }] += 1;
    }
    PerceptionReport {
        method,
        episodes: per.len(),
        outcomes,
        updates: all.len(),
        near_updates: near.len(),
        containment_near: share(&near, &|s| s.contained),
        containment_all: share(&all, &|s| s.contained),
        wrist_error_heard_median_m: links
            .get(wrist)
            .map_or(f64::NAN, |l| l.error_heard_median_m),
        wrist_error_heard_p95_m: links.get(wrist).map_or(f64::NAN, |l| l.error_heard_p95_m),
        wrist_best_error_heard_median_m: links
            .get(wrist)
            .map_or(f64::NAN, |l| l.best_error_heard_median_m),
        links,
        kept_near_median: quantile(near.iter().map(|s| s.kept as f64), 0.5),
        stand_in_share_near: share(&near, &|s| s.stood_in),
        stand_in_containment_near: {
            let stood: Vec<&Scored> = near.iter().copied().filter(|s| s.stood_in).collect();
            share(&stood, &|s| s.stand_in_contained)
        },
        guard_share_near: share(&near, &|s| s.guarded),
        guard_containment_near: {
            let guarded: Vec<&Scored> = near.iter().copied().filter(|s| s.guarded).collect();
            share(&guarded, &|s| s.guard_contained)
        },
        update_us_median: quantile(ns.iter().copied(), 0.5),
        update_us_p99: quantile(ns.iter().copied(), 0.99),
        lost: per.iter().map(|p| p.3).sum(),
        settings: settings.clone(),
    }
}

/// arm_1's links that have bodies, in the order [`score`] reports them.
pub fn link_names(scene: &Scene) -> Vec<String> {
    sera_sim::estimate::bodies_by_link(scene)
        .into_iter()
        .map(|(l, _)| scene.arms[OTHER].robot.links[l].name.clone())
        .collect()
}

/// The `q` quantile (nearest rank) of `v`; NaN when empty.
fn quantile(v: impl Iterator<Item = f64>, q: f64) -> f64 {
    let mut v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[i]
}

/// Writes every scored update as CSV (one row per update: episode, seed, mode, behaviour,
/// time, true clearance, heard lately, all contained, configurations kept, whether the
/// estimate stood in for arm_1 and held it, whether it guarded arm_2 and held it, then per link of arm_1 its
/// containment, error and reach) — what a plot of an episode's estimate reads.
///
/// # Errors
/// [`BenchError::File`] when the file cannot be written.
pub fn write_csv(
    path: &std::path::Path,
    scene: &Scene,
    scored: &[Scored],
) -> Result<(), BenchError> {
    use std::fmt::Write as _;
    let names = link_names(scene);
    let mut out = String::from(
        "episode,seed,mode,behaviour,t_s,clearance_m,heard,contained,kept,stood_in,stand_in_contained,guarded,guard_contained",
    );
    for n in &names {
        let _ = write!(out, ",{n}_contained,{n}_error_m,{n}_reach_m");
    }
    out.push('\n');
    for s in scored {
        let _ = write!(
            out,
            "{},{},{:?},{:?},{:.3},{:.4},{},{},{},{},{},{},{}",
            s.episode,
            s.seed,
            s.mode,
            s.behaviour,
            s.t_s,
            s.clearance_m,
            s.heard,
            s.contained,
            s.kept,
            s.stood_in,
            s.stand_in_contained,
            s.guarded,
            s.guard_contained
        );
        for l in &s.links {
            let _ = write!(out, ",{},{:.4},{:.4}", l.0, l.1, l.2);
        }
        out.push('\n');
    }
    std::fs::write(path, out).map_err(|e| BenchError::File {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
