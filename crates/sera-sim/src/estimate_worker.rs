//! The estimate of arm_1 updated beside the control cycle, one sensor frame late.
//!
//! An update of the particle filter ([`Arm1Estimator::update`]) weighs every particle by
//! every cone: milliseconds (tens of them with a multi-zone skin), where the cycle has one.
//! On a robot it runs on a core of its own and the cycle plans against the newest estimate
//! that is *done*. That is what this does, deterministically: at a frame of readings the
//! cycle hands them to the worker and takes the estimate of the frame before (waiting for
//! it if the worker is not through — a frame later it always is on a real machine, and
//! waiting keeps the result independent of how the threads were scheduled: same seed, same
//! episode). The estimate the cycle plans against is therefore one frame old when it comes
//! and two at worst before the next one does: the controller's staleness.
//!
//! What the cycle takes is what the estimate means for planning ([`EstimateSnapshot`]):
//! whether it stands for arm_1 at all ([`estimate_stands_in`], the rule the perception
//! bench scores too), its mean, its velocity and its pad.

use std::sync::mpsc::{self, Receiver, Sender};
use std::thread::JoinHandle;
use std::time::Instant;

use sera_sensors::Reading;

use crate::estimate::{Arm1Estimator, EstimatorStats};

/// The estimate stands for arm_1 only while every link of it is spread over the particles
/// by at most this (m); else the echoes do (the fallback, counted).
pub const ESTIMATE_MAX_SPREAD_M: f64 = 0.08;

/// ... and only once its particles have been weighed by readings this long since they
/// were drawn from the prior ([`Arm1Estimator::age`], s).
pub const ESTIMATE_SETTLE_S: f64 = 0.5;

/// Whether the estimate `e` stands for arm_1 after its last update (`lost_before`: its
/// count of losses before that update): not lost then, settled, and pinned down as
/// [`ESTIMATE_MAX_SPREAD_M`] and [`ESTIMATE_SETTLE_S`] say. The controller's rule (through
/// [`EstimateSnapshot`]), and what the perception bench scores as the stand-in.
pub fn estimate_stands_in(e: &Arm1Estimator, lost_before: usize) -> bool {
    estimate_settled(e, lost_before) && e.confident(ESTIMATE_MAX_SPREAD_M)
}

/// Whether the estimate `e` has settled after its last update: not lost then, its
/// particles weighed by readings for [`ESTIMATE_SETTLE_S`] since they were drawn from the
/// prior. A settled estimate too spread to stand for arm_1 still guards arm_2: its mean
/// (see [`EstimateSnapshot::settled`]).
pub fn estimate_settled(e: &Arm1Estimator, lost_before: usize) -> bool {
    e.stats.lost == lost_before && e.age() >= ESTIMATE_SETTLE_S
}

/// An estimated arm_1 whose mean joint speeds are all below this stands (rad/s).
pub const ESTIMATE_STANDING_RAD_S: f64 = 0.1;

/// What the cycle takes from one update of the estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct EstimateSnapshot {
    /// When the readings it was made from were taken (s).
    pub stamp: f64,
    /// Whether it stands for arm_1 ([`estimate_stands_in`]).
    pub stands_in: bool,
    /// Whether it has settled ([`estimate_settled`]): when it does not stand for arm_1,
    /// its mean grown by [`Self::inflate_m`] is kept clear of beside the echo points (the
    /// guard, [`crate::Spacetime::estimate_guard`]).
    pub settled: bool,
    /// Its mean configuration of arm_1.
    pub mean: Vec<f64>,
    /// Its joint velocity: the particles' mean where they agree on it ([`agreed_velocity`]),
    /// zero when every joint is below [`ESTIMATE_STANDING_RAD_S`] (its pad covers the
    /// rest).
    pub velocity: Vec<f64>,
    /// How far arm_1 may lie from the mean ([`Arm1Estimator::pad`], m).
    pub pad_m: f64,
    /// The least of it: each link's inflation alone ([`crate::EstimatorSettings::inflate_m`], m),
    /// the pad the controller shrinks to for a while after a hold that does not clear.
    pub inflate_m: f64,
    /// The filter's counters after the update.
    pub stats: EstimatorStats,
}

impl EstimateSnapshot {
    /// The snapshot of `e` after its update at `stamp` (`lost_before`: its losses before).
    pub fn of(e: &Arm1Estimator, stamp: f64, lost_before: usize) -> Self {
        let (velocity, spread) = e.velocity_moments();
        Self {
            stamp,
            stands_in: estimate_stands_in(e, lost_before),
            settled: estimate_settled(e, lost_before),
            mean: e.mean(),
            velocity: agreed_velocity(velocity, &spread),
            pad_m: e.pad(),
            inflate_m: e.settings.inflate_m,
            stats: e.stats.clone(),
        }
    }
}

/// The velocity the cycle continues arm_1 along, from the particles' mean joint velocity
/// `mean` and its spread over them (`spread`, the weighted standard deviation): a joint's
/// mean counts only where the particles agree on it (the mean at least one spread from 0),
/// and none does when every joint is below [`ESTIMATE_STANDING_RAD_S`].
///
/// Why: the readings pin down where arm_1 is far better than how it moves. The particles
/// of a standing arm_1 keep the speeds the motion model draws (a stop, or any speed up to
/// the limit), and their weighted mean is noise of 0.2–0.5 rad/s on the joints the echoes
/// leave open (measured on the 42 ultrasonic sensors, arm_1 parked for seconds beside
/// arm_2). Continued over the track's horizon that noise sweeps the estimated arm up to a
/// radian through space arm_1 does not occupy, and the governor, told arm_1 closes in,
/// slows arm_2 near it: in those episodes arm_2 hovered beside a parked arm_1 until the
/// time limit.
///
/// What this does not give is a good velocity of a moving arm_1: with the 42 ultrasonic
/// sensors and arm_1's first joint turning at 0.5 rad/s, the particles' mean said 0–0.36
/// rad/s and the agreed velocity mostly 0 (the mean *position* follows, and a finite
/// difference of it over 0.2 s gave 0.4–0.7 rad/s on that joint, but up to 2 rad/s of
/// noise on the wrist's). Either way a moving arm_1 is covered by the pad and by the next
/// frames, not by the prediction.
pub fn agreed_velocity(mut mean: Vec<f64>, spread: &[f64]) -> Vec<f64> {
    for (v, s) in mean.iter_mut().zip(spread) {
        if v.abs() < *s {
            *v = 0.0;
        }
    }
    if mean.iter().all(|x| x.abs() < ESTIMATE_STANDING_RAD_S) {
        mean.iter_mut().for_each(|x| *x = 0.0);
    }
    mean
}

/// One frame of readings handed over.
struct Job {
    stamp: f64,
    q2: Vec<f64>,
    readings: Vec<Reading>,
}

/// An [`Arm1Estimator`] on a thread of its own.
pub struct EstimateWorker {
    jobs: Option<Sender<Job>>,
    /// Each update's snapshot and its wall time (ns).
    done: Receiver<(EstimateSnapshot, u64)>,
    /// How long the last [`Self::exchange`] waited for the worker (ns).
    waited_ns: u64,
    /// A frame was handed over whose estimate has not been taken.
    pending: bool,
    /// The thread ended (it panicked): no estimate from now on.
    dead: bool,
    handle: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for EstimateWorker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EstimateWorker")
            .field("pending", &self.pending)
            .field("dead", &self.dead)
            .finish_non_exhaustive()
    }
}

impl EstimateWorker {
    /// Starts the thread that owns `estimator`.
    ///
    /// # Errors
    /// When the thread cannot be started.
    pub fn spawn(mut estimator: Arm1Estimator) -> std::io::Result<Self> {
        let (jobs, inbox) = mpsc::channel::<Job>();
        let (outbox, done) = mpsc::channel();
        let handle = std::thread::Builder::new()
            .name("sera-estimate".into())
            .spawn(move || {
                for job in inbox {
                    let lost = estimator.stats.lost;
                    let t0 = Instant::now();
                    estimator.update(job.stamp, &job.q2, &job.readings);
                    let snapshot = EstimateSnapshot::of(&estimator, job.stamp, lost);
                    let ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
                    if outbox.send((snapshot, ns)).is_err() {
                        break;
                    }
                }
            })?;
        Ok(Self {
            jobs: Some(jobs),
            done,
            pending: false,
            dead: false,
            waited_ns: 0,
            handle: Some(handle),
        })
    }

    /// Hands the readings taken at `stamp` (arm_2 at `q2`) over and returns the estimate of
    /// the frame handed over before with the wall time its update took (ns), waiting for it
    /// if need be; `None` at the first frame and once the thread has ended. The same as
    /// [`Self::take`] then [`Self::hand`].
    pub fn exchange(
        &mut self,
        stamp: f64,
        q2: &[f64],
        readings: &[Reading],
    ) -> Option<(EstimateSnapshot, u64)> {
        let before = self.take();
        self.hand(stamp, q2, readings);
        before
    }

    /// The estimate of the frame handed over last with the wall time its update took (ns),
    /// waiting for it if need be; `None` when none is pending and once the thread has ended.
    pub fn take(&mut self) -> Option<(EstimateSnapshot, u64)> {
        self.waited_ns = 0;
        if self.dead || !self.pending {
            return None;
        }
        let t0 = Instant::now();
        let got = self.done.recv();
        self.waited_ns = u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.pending = false;
        match got {
            Ok(s) => Some(s),
            Err(_) => {
                self.dead = true;
                None
            }
        }
    }

    /// Hands the readings taken at `stamp` (arm_2 at `q2`) over to the worker, whose estimate
    /// of them the next [`Self::take`] returns.
    ///
    /// Why apart from [`Self::take`]: the controller takes the estimate at the start of a
    /// cycle and hands the new frame over once its setpoint is out. A worker woken in the
    /// middle of the cycle may be given the cycle's own core (a woken thread preempts the
    /// one that woke it): with another benchmark on the other core, 0.3–0.5 % of the cycles
    /// took over 1 ms of their thread's CPU time with the frame handed over at the start,
    /// 0.02–0.03 % with it handed over at the end.
    pub fn hand(&mut self, stamp: f64, q2: &[f64], readings: &[Reading]) {
        if self.dead {
            return;
        }
        let job = Job {
            stamp,
            q2: q2.to_vec(),
            readings: readings.to_vec(),
        };
        self.pending = self.jobs.as_ref().is_some_and(|j| j.send(job).is_ok());
        self.dead = !self.pending;
    }

    /// How long the last [`Self::take`] (or [`Self::exchange`]) waited for the worker to be
    /// through (ns): the simulator runs faster than real time, so that it waits where a
    /// robot, whose frames are a sensor period apart, would not if the update takes less.
    pub fn waited_ns(&self) -> u64 {
        self.waited_ns
    }

    /// Has the thread ended early (it panicked)?
    pub fn is_dead(&self) -> bool {
        self.dead
    }
}

impl Drop for EstimateWorker {
    fn drop(&mut self) {
        // Closing the jobs ends the thread's loop once it is through with the last one.
        self.jobs = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::EstimatorSettings;
    use sera_scene::{QueryContext, Scene};
    use sera_sensors::{face_centre_sites, Sensor, SensorArray, UltrasonicModel};
    use std::sync::Arc;

    #[test]
    fn the_worker_returns_each_frames_estimate_one_frame_late_as_the_filter_made_it() {
        let scene = Arc::new(Scene::builtin("dual_manipulator_h").expect("builtin scene"));
        let sites = face_centre_sites(&scene, 1);
        let sensor: Sensor = Arc::new(UltrasonicModel::default());
        let estimator = || {
            Arm1Estimator::new(
                scene.clone(),
                sites.clone(),
                sensor.clone(),
                EstimatorSettings {
                    particles: 60,
                    seed: 3,
                    ..EstimatorSettings::default()
                },
            )
        };
        let mut direct = estimator();
        let mut worker = EstimateWorker::spawn(estimator()).expect("thread");
        let mut array = SensorArray::new(sites.clone(), sensor.clone(), 5);
        let mut ctx = QueryContext::new(&scene);
        let q2 = [0.9, -0.2, 0.5, 0.0, 0.3, 0.0];
        let mut expected: Vec<EstimateSnapshot> = Vec::new();
        let mut readings = Vec::new();
        for k in 0..8_u32 {
            let t = sensor.period_s() * f64::from(k);
            let q1 = [-0.6 + 0.05 * f64::from(k), -0.1, 0.7, 0.1, 0.3, 0.0];
            ctx.set_configuration(&[&q1, &q2]);
            readings.clear();
            array.poll(t, &ctx, &mut readings);
            let lost = direct.stats.lost;
            direct.update(t, &q2, &readings);
            expected.push(EstimateSnapshot::of(&direct, t, lost));
            let got = worker.exchange(t, &q2, &readings);
            if k == 0 {
                assert!(
                    got.is_none(),
                    "no estimate before the first frame is through"
                );
            } else {
                assert_eq!(
                    got.map(|g| g.0).as_ref(),
                    Some(&expected[k as usize - 1]),
                    "frame {k}"
                );
            }
        }
        assert!(!worker.is_dead());
        assert!(expected.iter().any(|s| s.stats.updates > 0));
        // Taken apart, as the controller does: the last frame's estimate once, then none.
        assert_eq!(worker.take().map(|g| g.0).as_ref(), expected.last());
        assert!(
            worker.take().is_none(),
            "one estimate per frame handed over"
        );
    }

    #[test]
    fn a_joint_counts_as_moving_only_where_the_particles_agree_on_it() {
        // Joint 0: mean inside its spread (noise); joint 1: well outside it.
        let v = agreed_velocity(vec![0.3, -0.9, 0.05], &[0.5, 0.2, 0.01]);
        assert_eq!(v, vec![0.0, -0.9, 0.05]);
        // Agreed on, but every joint below the standing speed: standing.
        let v = agreed_velocity(vec![0.05, -0.08, 0.0], &[0.0, 0.0, 0.0]);
        assert_eq!(v, vec![0.0; 3]);
    }

    /// The velocity snapshots of a filter reading arm_1 through the 42 ultrasonic sensors,
    /// arm_1 at `q1(t)`, from 0.5 s on (settled).
    fn velocities(q1: impl Fn(f64) -> [f64; 6]) -> Vec<(Vec<f64>, Vec<f64>)> {
        let scene = Arc::new(Scene::builtin("dual_manipulator_h").expect("builtin scene"));
        let sites = face_centre_sites(&scene, 1);
        let sensor: Sensor = Arc::new(UltrasonicModel::default());
        let mut e = Arm1Estimator::new(
            scene.clone(),
            sites.clone(),
            sensor.clone(),
            EstimatorSettings {
                particles: 200,
                seed: 11,
                ..EstimatorSettings::default()
            },
        );
        let mut array = SensorArray::new(sites, sensor.clone(), 5);
        let mut ctx = QueryContext::new(&scene);
        let q2 = [1.0, -0.1, 0.6, -0.2, 0.1, 0.0];
        let mut readings = Vec::new();
        let mut out = Vec::new();
        for k in 0..60_u32 {
            let t = sensor.period_s() * f64::from(k);
            let q = q1(t);
            ctx.set_configuration(&[&q, &q2]);
            readings.clear();
            array.poll(t, &ctx, &mut readings);
            let lost = e.stats.lost;
            e.update(t, &q2, &readings);
            if t >= 0.5 {
                out.push((
                    EstimateSnapshot::of(&e, t, lost).velocity,
                    e.mean_velocity(),
                ));
            }
        }
        out
    }

    #[test]
    fn a_parked_arm_1_is_estimated_standing() {
        // arm_1 parked beside arm_2 (a scripted park of the tuning episodes, 10 cm from
        // arm_2's target): the particles' raw mean velocity is noise, the snapshot's is 0.
        let got = velocities(|_| [-0.48, 0.2, 0.25, 0.11, 0.09, 0.0]);
        let standing = got
            .iter()
            .filter(|(v, _)| v.iter().all(|x| *x == 0.0))
            .count();
        let raw_fast = got
            .iter()
            .filter(|(_, m)| m.iter().any(|x| x.abs() >= ESTIMATE_STANDING_RAD_S))
            .count();
        assert!(
            standing * 10 >= got.len() * 9,
            "standing in {standing} of {} snapshots (raw mean above the standing speed in {raw_fast})",
            got.len()
        );
    }
}
