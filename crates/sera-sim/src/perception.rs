//! What arm_2 knows of arm_1, and how fast it may move because of it — shared by every
//! controller so that all planners see the same sensors and keep the same separation.
//!
//! [`Perception`] turns sensor echoes into remembered obstacle points (the known geometry —
//! arm_2 itself and the table — explains some echoes; the rest is the other arm), each with
//! the approach speed `v_h` of what it belongs to: the least-squares rate at which the last
//! echoes of that sensor came nearer, less the speed at which the sensor itself moved along
//! its axis (three echoes within 0.25 s; before that `other_speed_m_s`, or with `memory` the
//! rate of a remembered standing point within [`STANDING_AGAIN_M`]). Blind-zone readings
//! count as obstacles at the minimum range.
//!
//! [`Perception::govern`] enforces the separation distance `S` of
//! [`Separation::safety_distance`] by scaling the step toward the next waypoint to the
//! largest speed every remembered point allows (motions that increase the distance to every
//! constraining point are not slowed), or by a protective stop.

use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use sera_graph::roadmap::distance;
use sera_scene::{PairMask, QueryContext, Scene, SweptSettings};
use sera_sensors::{Echo, RangeSensor, Sensor, SensorSite, Status, TargetFilter};

use crate::control::Observation;
use crate::error::SimError;
use crate::separation::Separation;

/// Whether the known geometry's answer `known` (what the sensor would read of arm_2 itself
/// and the table) explains a reading of `status` at `range` (the minimum range for the
/// blind zone): a range within 3σ + 1 cm of the known one, or the blind zone where the known
/// geometry is in it. What it does not explain is arm_1.
pub fn explains(model: &dyn RangeSensor, known: Echo, status: Status, range: f64) -> bool {
    match known {
        Echo::Range(e) => (e - range).abs() <= 3.0 * model.noise_sigma_m() + 0.01,
        Echo::BelowMinRange => status == Status::BelowMinRange,
        Echo::NoEcho => false,
    }
}

/// A remembered obstacle point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Where (world).
    pub p: Point3<f64>,
    /// When it was seen (s).
    pub seen: f64,
    /// The range it was seen at (m), for its uncertainty.
    pub range: f64,
    /// Approach speed of what it belongs to (m/s).
    pub v_h: f64,
}

/// The approach speed below which a remembered point is taken for something standing
/// (m/s): the rate estimate's noise is ~0.02 m/s at rest.
pub const STANDING_M_S: f64 = 0.05;

/// A new echo this near a remembered standing point is that point seen again (m): within
/// the sensors' noise (3σ = 9 mm) and what a standing surface's echo moves as arm_2 moves.
pub const STANDING_AGAIN_M: f64 = 0.02;

/// The range up to which a standing point is remembered for long (m): nearer, the cone's
/// lateral spread is small (≤ 2.6 cm) and what was seen is where it is; farther, a point
/// stands for a wide patch and is seen again before it matters.
pub const PERSIST_RANGE_M: f64 = 0.2;

/// The fastest a surface of arm_1 is taken to close in between two echoes of one sensor
/// (m/s) for the echoes to be of one surface: a range that jumps by more (less the sensor's
/// own motion along its axis) is another surface entering the cone — as arm_2 moves past a
/// standing arm_1, a sensor's echo leaps from one link to a nearer one, and a rate fitted
/// across the leap reads as an approach of 0.5 m/s or more where nothing moves. Tuned on
/// seeds 200–599 (0.5, 1 and 2 m/s tried); two leaps toward the sensor in one window are
/// taken for what they look like, something fast coming.
pub const SURFACE_JUMP_M_S: f64 = 1.0;

/// How far back [`Perception::trust`] counts lost readings (s).
pub const TRUST_WINDOW_S: f64 = 1.0;

/// One echo of a sensor: time, range, sensor origin, sensor axis.
type EchoRecord = (f64, f64, Point3<f64>, Vector3<f64>);

/// The obstacle memory of one arm and its geometry.
#[derive(Debug)]
pub struct Perception {
    sites: Vec<SensorSite>,
    model: Sensor,
    /// The arm alone with the table: the known geometry.
    known: Arc<Scene>,
    bundle: Vec<Vector3<f64>>,
    /// Lever bounds of the arm's links (per link, per joint).
    levers: Vec<Vec<f64>>,
    memory: Vec<Obstacle>,
    history: Vec<Vec<EchoRecord>>,
    /// Per sensing step of the last second: (time, readings lost, readings) — how far the
    /// sensors can be trusted now ([`Perception::trust`]).
    losses: std::collections::VecDeque<(f64, u32, u32)>,
    /// The memory changed since this was last cleared.
    pub dirty: bool,
}

/// What [`Perception::govern`] decided for one control step.
#[derive(Debug, Clone, PartialEq)]
pub struct Governed {
    /// The setpoint: a step toward the waypoint at the allowed speed (or the arm's own
    /// configuration when stopped).
    pub setpoint: Vec<f64>,
    /// Speed scale applied (0–1).
    pub scale: f64,
    /// The constraining point's `S` at that speed (m; 0 if none constrains).
    pub safety_m: f64,
    /// Protective stop.
    pub stopped: bool,
    /// A fresh echo closes in faster than `evade_min_speed_m_s` within `S` of the arm.
    pub approached: bool,
    /// Smallest distance from the arm's links to a remembered point (m).
    pub min_distance_m: f64,
}

impl Perception {
    /// The perception of `arm` of `scene` through `sites`.
    ///
    /// # Errors
    /// When the arm is not in the scene.
    pub fn new(
        scene: &Scene,
        arm: usize,
        sites: Vec<SensorSite>,
        model: Sensor,
    ) -> Result<Self, SimError> {
        // `only_arm` refuses an arm the scene does not have.
        let known = Arc::new(scene.only_arm(arm)?);
        let levers = scene.arms[arm].displacement_bounds.clone();
        let bundle = model.bundle();
        let n = sites.len();
        Ok(Self {
            sites,
            model,
            known,
            bundle,
            levers,
            memory: Vec::new(),
            history: vec![Vec::new(); n],
            losses: std::collections::VecDeque::new(),
            dirty: false,
        })
    }

    /// The sensor model.
    pub fn model(&self) -> &Sensor {
        &self.model
    }

    /// The known geometry (the arm alone with the statics).
    pub fn known(&self) -> Arc<Scene> {
        self.known.clone()
    }

    /// The remembered points.
    pub fn memory(&self) -> &[Obstacle] {
        &self.memory
    }

    /// Their positions.
    pub fn points(&self) -> Vec<Point3<f64>> {
        self.memory.iter().map(|o| o.p).collect()
    }

    /// The remembered points as `[x, y, z]` (what controllers report and MPNet encodes).
    pub fn points_xyz(&self) -> Vec<[f64; 3]> {
        self.memory.iter().map(|o| [o.p.x, o.p.y, o.p.z]).collect()
    }

    /// Adds points known by other means (tests), seen as they say.
    pub fn remember(&mut self, points: impl IntoIterator<Item = Obstacle>) {
        self.memory.extend(points);
        self.dirty = true;
    }

    /// How much nearer than where it was seen a point may be at `now`: its approach speed
    /// over its age, the age counted up to `memory_s`. Beyond that a remembered point is what
    /// it was, something standing there: what moves on is seen again, as a new point with
    /// its own speed (without `memory` no point is older than `memory_s`).
    pub fn growth(o: &Obstacle, s: &Separation, now: f64) -> f64 {
        o.v_h * (now - o.seen).clamp(0.0, s.memory_s)
    }

    /// How far from a remembered point the parts of arm_1 no sensor has seen may reach (m):
    /// `unseen_m` with `unseen`.
    pub fn unseen(o: &Obstacle, s: &Separation) -> f64 {
        if s.unseen && o.v_h <= STANDING_M_S {
            s.unseen_m
        } else {
            0.0
        }
    }

    /// Forgets old points and turns this step's readings into remembered points. With
    /// `memory` a point is forgotten only when a sensor now sees past it — it lies
    /// inside a reading's cone (1 cm inside its edge), nearer than the echo by 3σ + 2 cm or
    /// within range of a reading without echo — or after `memory_max_s`; a new point within
    /// 1 cm of a remembered one replaces it.
    pub fn sense(&mut self, obs: &Observation, s: &Separation) {
        let t = obs.t;
        let before = self.memory.len();
        // What approaches moves on: only standing things are remembered for long.
        let keep = |o: &Obstacle| {
            if s.memory && o.v_h <= STANDING_M_S && o.range <= PERSIST_RANGE_M {
                s.memory_max_s
            } else {
                s.memory_s
            }
        };
        self.memory.retain(|o| t - o.seen <= keep(o));
        self.dirty |= self.memory.len() != before;
        if !obs.readings.is_empty() {
            let lost = obs
                .readings
                .iter()
                .filter(|r| r.status == Status::Dropout)
                .count();
            self.losses
                .push_back((t, lost as u32, obs.readings.len() as u32));
        }
        while self
            .losses
            .front()
            .is_some_and(|l| t - l.0 > TRUST_WINDOW_S)
        {
            self.losses.pop_front();
        }
        if s.blind || obs.readings.is_empty() {
            return;
        }
        let known = self.known.clone();
        let mut ctx = QueryContext::new(&known);
        ctx.set_configuration(&[obs.q]);
        if s.memory {
            self.clear_seen_past(&ctx, obs);
        }
        for r in obs.readings {
            // Something in the blind zone is an obstacle at the minimum range.
            let range = match (r.status, r.range_m) {
                (Status::Echo, Some(range)) => range,
                (Status::BelowMinRange, _) => self.model.min_range_m(),
                _ => continue,
            };
            let Some(site) = self.sites.get(r.sensor) else {
                continue;
            };
            // Does the known geometry (the arm itself, the table) explain this echo?
            let known_site = SensorSite {
                arm: 0,
                ..site.clone()
            };
            let explained = explains(
                &*self.model,
                self.model
                    .echo(&ctx, &known_site, TargetFilter::ALL, &self.bundle),
                r.status,
                range,
            );
            if explained {
                continue;
            }
            let pose = ctx.link_poses(0)[site.link.0] * site.link_from_sensor;
            let origin = Point3::from(pose.translation.vector);
            let axis = pose.rotation * Vector3::x();
            let p = origin + axis * range;
            let h = &mut self.history[r.sensor];
            h.retain(|e| t - e.0 <= 0.25);
            h.push((t, range, origin, axis));
            // (With `memory`; the paper's controller fits across every echo of the window.)
            let jump = if s.memory {
                SURFACE_JUMP_M_S
            } else {
                f64::INFINITY
            };
            let v_h =
                if let Some(rate) = approach_rate(h, &axis, jump, self.model.noise_sigma_m()) {
                    rate
                } else if let Some(m) = self.memory.iter().find(|m| {
                    s.memory && m.v_h <= STANDING_M_S && (m.p - p).norm() <= STANDING_AGAIN_M
                }) {
                    // Too few echoes for a rate, where a point stood a moment ago (with
                    // `memory`): what stood there still does (one that moved would not be seen
                    // in the same place).
                    m.v_h
                } else {
                    s.other_speed_m_s
                };
            let o = Obstacle {
                p,
                seen: t,
                range,
                v_h,
            };
            let same = s
                .memory
                .then(|| self.memory.iter().position(|m| (m.p - p).norm() <= 0.01))
                .flatten();
            match same {
                // The same place seen again: the memory says what it said.
                Some(k) => self.memory[k] = o,
                None => {
                    self.memory.push(o);
                    self.dirty = true;
                }
            }
        }
    }

    /// Free-space evidence: forgets the remembered points this step's readings see past.
    fn clear_seen_past(&mut self, ctx: &QueryContext, obs: &Observation) {
        let tan = self.model.half_angle_rad().tan();
        let before = self.memory.len();
        for r in obs.readings {
            let limit = match (r.status, r.range_m) {
                (Status::Echo, Some(range)) => range - 3.0 * self.model.noise_sigma_m() - 0.02,
                (Status::NoEcho, _) => self.model.max_range_m() - 0.01,
                _ => continue,
            };
            let Some(site) = self.sites.get(r.sensor) else {
                continue;
            };
            let pose = ctx.link_poses(0)[site.link.0] * site.link_from_sensor;
            let origin = Point3::from(pose.translation.vector);
            let axis = pose.rotation * Vector3::x();
            let min = self.model.min_range_m();
            self.memory.retain(|o| {
                let v = o.p - origin;
                let along = v.dot(&axis);
                let lateral = (v - axis * along).norm();
                let seen_past = along > min && along < limit && lateral + 0.01 <= along * tan;
                !seen_past
            });
        }
        self.dirty |= self.memory.len() != before;
    }

    /// Distances from the arm's links at `q` to each remembered point.
    pub fn distances(&self, ctx: &mut QueryContext, q: &[f64]) -> Vec<f64> {
        ctx.set_configuration(&[q]);
        self.memory
            .iter()
            .map(|o| ctx.arm_point_distance(&o.p, f64::INFINITY))
            .collect()
    }

    /// Is the arm at `q` free of the known geometry (table, itself) and at least `radii[k]`
    /// from every remembered point `k`? `ctx` queries [`Perception::known`]. (The state test
    /// of the sampling planners; SERA's roadmap nodes use the same radii.)
    pub fn config_free(&self, ctx: &mut QueryContext, q: &[f64], radii: &[f64]) -> bool {
        if ctx.in_collision_with(&[q], PairMask::ALL) {
            return false;
        }
        radii.is_empty()
            || self
                .distances(ctx, q)
                .iter()
                .zip(radii)
                .all(|(d, r)| d >= r)
    }

    /// Is the straight joint motion `a → b` free: the swept check against the known
    /// geometry, and every 0.05 rad along it at least `radii[k]` from point `k`?
    pub fn motion_free(&self, ctx: &mut QueryContext, a: &[f64], b: &[f64], radii: &[f64]) -> bool {
        if !radii.is_empty() {
            let n = (distance(a, b) / 0.05).ceil().max(1.0) as usize;
            let mut q = vec![0.0; a.len()];
            for k in 0..=n {
                let s = k as f64 / n as f64;
                for (x, (u, v)) in q.iter_mut().zip(a.iter().zip(b)) {
                    *x = u + s * (v - u);
                }
                if self
                    .distances(ctx, &q)
                    .iter()
                    .zip(radii)
                    .any(|(d, r)| d < r)
                {
                    return false;
                }
            }
        }
        ctx.swept_check(&[a], &[b], PairMask::ALL, &SweptSettings::default())
            .is_free()
    }

    /// Per-point radii a waypoint must keep at time `now`: `S(v_r = 0)` (+ `extra`) plus
    /// how far the point may have come since it was seen, never beyond the arm's current
    /// distance `current` to it (so the arm can always move away).
    pub fn radii(&self, s: &Separation, current: &[f64], extra: f64, now: f64) -> Vec<f64> {
        self.radii_uncapped(s, extra, now)
            .into_iter()
            .zip(current)
            .map(|(r, &d)| r.min(d - 1e-3).max(0.0))
            .collect()
    }

    /// [`Self::radii`] without the cap at the arm's current distance: what a motion the arm
    /// need not take (a shortcut) must keep.
    pub fn radii_uncapped(&self, s: &Separation, extra: f64, now: f64) -> Vec<f64> {
        self.memory
            .iter()
            .map(|o| {
                s.safety_distance(&*self.model, 0.0, 1.0, o.range, o.v_h)
                    + Self::growth(o, s, now)
                    + Self::unseen(o, s)
                    + extra
            })
            .collect()
    }

    /// Largest point speed of the arm per unit joint speed along `dir` (m/s per rad/s of
    /// the fastest joint).
    pub fn point_speed_per_rad(&self, dir: &[f64]) -> f64 {
        let m = dir.iter().map(|x| x.abs()).fold(0.0, f64::max);
        if m <= 0.0 {
            return 0.0;
        }
        self.levers
            .iter()
            .map(|row| {
                row.iter()
                    .zip(dir)
                    .map(|(r, d)| r * d.abs() / m)
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
    }

    /// Does moving from `q` along `u` (joint direction, fastest joint 1) at `omega` rad/s
    /// keep the separation from every remembered point, *along the motion it would make*?
    /// The motion checked is the worst the controller commits to: on at `omega` for the
    /// reaction time `T_r`, then braking at `joint_accel` to rest, continued straight. At
    /// samples every `STEP_RAD` (0.02 rad) of it the arm's links must keep
    /// `v_h τ + growth + Z_d + C + gap` from point `k`, `τ` the time of the next sample
    /// (`growth` = [`Self::growth`], `gap` = how far a link point moves between samples,
    /// half the lever bound × the step): so at every instant, the point `Z_d` off where it
    /// was seen and `v_h τ` nearer, is still `C` away.
    ///
    /// This is the ISO/TS 15066 separation with *directed* speeds: `v_r T_r + v_r T_s / 2`
    /// becomes the distance arm_2's links actually close toward each point, so moving away
    /// or sideways is not slowed; straight at a point it is the formula's own bound.
    /// `active`: the points that can be reached at all (the others are skipped); `terms`:
    /// every remembered point's own terms now, by its index.
    #[allow(clippy::too_many_arguments)]
    fn braking_clear(
        &self,
        s: &Separation,
        ctx: &mut QueryContext,
        q: &[f64],
        u: &[f64],
        omega: f64,
        lever: f64,
        active: &[usize],
        terms: &[PointTerms],
    ) -> bool {
        const STEP_RAD: f64 = 0.02;
        let t_r = s.reaction_s(&*self.model);
        let t_s = omega / s.joint_accel;
        let theta_end = omega * t_r + omega * t_s / 2.0;
        // Time at which the motion has travelled `theta` (rad of the fastest joint).
        let time_at = |theta: f64| -> f64 {
            if omega <= 0.0 {
                0.0
            } else if theta <= omega * t_r {
                theta / omega
            } else {
                // θ = ω T_r + ω τ' − α τ'² / 2 for τ' after T_r.
                let x = theta - omega * t_r;
                let disc = (omega * omega - 2.0 * s.joint_accel * x).max(0.0);
                t_r + (omega - disc.sqrt()) / s.joint_accel
            }
        };
        let gap = lever * STEP_RAD / 2.0;
        let n = (theta_end / STEP_RAD).ceil().max(1.0) as usize;
        let mut qs = vec![0.0; q.len()];
        for i in 0..=n {
            let theta = theta_end * i as f64 / n as f64;
            // The time of the next sample (the motion's end for the last: at rest there,
            // the other still comes for `T_r + T_s`), so that every instant up to the next
            // sample is covered.
            let tau = if i + 1 >= n {
                t_r + t_s
            } else {
                time_at(theta_end * (i + 1) as f64 / n as f64)
            };
            for (x, (a, d)) in qs.iter_mut().zip(q.iter().zip(u)) {
                *x = a + d * theta;
            }
            ctx.set_configuration(&[&qs]);
            for &k in active {
                let (o, m) = (&self.memory[k], &terms[k]);
                let need = o.v_h * tau
                    + m.growth
                    + m.unseen
                    + m.uncertainty
                    + s.margin_m
                    + if omega > 0.0 { gap } else { 0.0 };
                if ctx.arm_point_distance(&o.p, need) < need {
                    return false;
                }
            }
        }
        // Resting at the end, the other keeps coming until the next reading: covered by
        // `τ = T_r + T_s` at the last sample.
        true
    }

    /// Approached: a fresh echo, closing in faster than the rate estimate's noise
    /// (`evade_min_speed_m_s`), within its standing `S` of the arm.
    fn approached(&self, s: &Separation, current: &[f64], t: f64) -> bool {
        self.memory.iter().zip(current).any(|(o, &d)| {
            o.v_h > s.evade_min_speed_m_s
                && t - o.seen <= self.model.period_s()
                && d - Self::growth(o, s, t)
                    < s.safety_distance(&*self.model, 0.0, 1.0, o.range, o.v_h)
        })
    }

    /// Does one full-speed control step from `q` along `dir` (not zero) take the arm
    /// farther from every point `ks` than `current`?
    fn moves_away(
        &self,
        s: &Separation,
        ctx: &mut QueryContext,
        q: &[f64],
        dir: &[f64],
        ks: &[usize],
        current: &[f64],
    ) -> bool {
        let m = dir.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let h = (s.joint_speed * s.control_dt_s).min(m);
        let probe: Vec<f64> = q.iter().zip(dir).map(|(q, d)| q + d * h / m).collect();
        ctx.set_configuration(&[&probe]);
        // Farther than `current[k]` (a bound: nearer links than that are all it computes).
        ks.iter()
            .all(|&k| ctx.arm_point_distance(&self.memory[k].p, current[k]) > current[k])
    }

    /// [`Self::govern`] with directed speeds (feature `directional`): the largest speed
    /// whose braking motion [`Self::braking_clear`] passes (full speed, else bisection in
    /// six halvings), a protective stop when none does — unless the step moves away from
    /// every point it would violate.
    fn govern_directed(
        &self,
        s: &Separation,
        ctx: &mut QueryContext,
        q: &[f64],
        target: &[f64],
        current: &[f64],
        t: f64,
    ) -> Governed {
        let dir: Vec<f64> = target.iter().zip(q).map(|(a, b)| a - b).collect();
        let m = dir.iter().map(|x| x.abs()).fold(0.0, f64::max);
        let min_d = current.iter().copied().fold(f64::INFINITY, f64::min);
        let approached = self.approached(s, current, t);
        if m <= 1e-12 {
            return Governed {
                setpoint: target.to_vec(),
                scale: 1.0,
                safety_m: 0.0,
                stopped: false,
                approached,
                min_distance_m: min_d,
            };
        }
        let u: Vec<f64> = dir.iter().map(|d| d / m).collect();
        let lever = self.point_speed_per_rad(&dir);
        let w_full = s.joint_speed;
        // Only points the braking motion at full speed could come near.
        let t_r = s.reaction_s(&*self.model);
        let reach_t = t_r + w_full / s.joint_accel;
        let reach = lever * (w_full * t_r + w_full * w_full / (2.0 * s.joint_accel));
        // Each point's own terms of the separation, once (the braking checks read them at
        // every sample of every speed they try).
        let terms: Vec<PointTerms> = self
            .memory
            .iter()
            .map(|o| PointTerms {
                growth: Self::growth(o, s, t),
                unseen: Self::unseen(o, s),
                uncertainty: s.uncertainty(&*self.model, o.range),
            })
            .collect();
        let active: Vec<usize> = self
            .memory
            .iter()
            .zip(current)
            .zip(&terms)
            .enumerate()
            .filter(|(_, ((o, &d), m))| {
                d < reach
                    + o.v_h * reach_t
                    + m.growth
                    + m.unseen
                    + m.uncertainty
                    + s.margin_m
                    + lever * 0.01
            })
            .map(|(k, _)| k)
            .collect();
        let clear = |ctx: &mut QueryContext, w: f64| {
            self.braking_clear(s, ctx, q, &u, w, lever, &active, &terms)
        };
        let mut scale = if active.is_empty() || clear(ctx, w_full) {
            1.0
        } else if !clear(ctx, 0.0) {
            0.0
        } else {
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..6 {
                let mid = 0.5 * (lo + hi);
                if clear(ctx, mid * w_full) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo
        };
        // Moving away from every point within reach is never held.
        if scale <= 1e-3 && self.moves_away(s, ctx, q, &u, &active, current) {
            scale = 1.0;
        }
        // Already nearer some standing points than their separation distance (their
        // uncertainty grew while they went unseen; a wedge between points seen from several
        // sides): moving away from those is not held either, at the speed the others allow
        // — else every way out of the wedge would come nearer one of the rest and the arm
        // would stand, violating, for as long as they are remembered. (Not when one of them
        // approaches: standing, arm_2 is not at fault.)
        if scale <= 1e-3 {
            let t_r = s.reaction_s(&*self.model);
            let (near, rest): (Vec<usize>, Vec<usize>) = active.iter().partition(|&&k| {
                let (o, m) = (&self.memory[k], &terms[k]);
                current[k] < o.v_h * t_r + m.growth + m.unseen + m.uncertainty + s.margin_m
            });
            let standing = near.iter().all(|&k| self.memory[k].v_h <= STANDING_M_S);
            if !near.is_empty() && standing && self.moves_away(s, ctx, q, &u, &near, current) {
                for w in [1.0, 0.5, 0.25] {
                    if self.braking_clear(s, ctx, q, &u, w * w_full, lever, &rest, &terms) {
                        scale = w;
                        break;
                    }
                }
            }
        }
        let scale = scale.min(self.trust());
        let stopped = scale <= 1e-3;
        let setpoint = if stopped {
            q.to_vec()
        } else {
            let h = (scale * s.joint_speed * s.control_dt_s).min(m);
            q.iter().zip(&u).map(|(q, d)| q + d * h).collect()
        };
        Governed {
            setpoint,
            scale: if stopped { 0.0 } else { scale },
            safety_m: 0.0,
            stopped,
            approached,
            min_distance_m: min_d,
        }
    }

    /// The share of readings that arrived in the last [`TRUST_WINDOW_S`] (1 with none
    /// lost): the governor moves no faster than this share of its speed, so that an array
    /// losing readings — each lost reading a longer blind interval than the separation
    /// distance assumes — slows the arm down in proportion.
    pub fn trust(&self) -> f64 {
        let (lost, all) = self
            .losses
            .iter()
            .fold((0u32, 0u32), |(l, a), e| (l + e.1, a + e.2));
        if all == 0 || lost == 0 {
            1.0
        } else {
            1.0 - f64::from(lost) / f64::from(all)
        }
    }

    /// One step from `q` toward `target` at the largest speed the separation distance
    /// allows (`current` = [`Self::distances`] at `q`): with `directional` the
    /// separation checked every 0.02 rad along the braking motion arm_2 would make, else
    /// the paper's formula with arm_2's largest point speed toward every point.
    pub fn govern(
        &self,
        s: &Separation,
        ctx: &mut QueryContext,
        q: &[f64],
        target: &[f64],
        current: &[f64],
        t: f64,
    ) -> Governed {
        if s.directional {
            return self.govern_directed(s, ctx, q, target, current, t);
        }
        let dir: Vec<f64> = target.iter().zip(q).map(|(a, b)| a - b).collect();
        let lever = self.point_speed_per_rad(&dir);
        let full = s.joint_speed * lever;
        let mut scale: f64 = 1.0;
        let mut safety = 0.0;
        let mut constraining = Vec::new();
        for (k, (o, &d)) in self.memory.iter().zip(current).enumerate() {
            // A point seen `age` ago may have come `v_h · age` nearer since.
            let d = d - Self::growth(o, s, t) - Self::unseen(o, s);
            let v = s.allowed_speed(&*self.model, d, lever, o.range, o.v_h);
            if v < full {
                constraining.push(k);
                let sc = if full > 0.0 { (v / full).max(0.0) } else { 1.0 };
                if sc < scale {
                    scale = sc;
                    safety = s.safety_distance(&*self.model, v.max(0.0), lever, o.range, o.v_h);
                }
            }
        }
        let m = dir.iter().map(|x| x.abs()).fold(0.0, f64::max);
        // Moving away from every constraining point is never slowed.
        if scale < 1.0
            && !constraining.is_empty()
            && m > 0.0
            && self.moves_away(s, ctx, q, &dir, &constraining, current)
        {
            scale = 1.0;
        }
        let scale = scale.min(self.trust());
        let stopped = scale <= 1e-3 && m > 1e-9;
        let approached = self.approached(s, current, t);
        let setpoint = if stopped {
            q.to_vec()
        } else if m > 0.0 {
            let h = (scale * s.joint_speed * s.control_dt_s).min(m);
            q.iter().zip(&dir).map(|(q, d)| q + d * h / m).collect()
        } else {
            target.to_vec()
        };
        Governed {
            setpoint,
            scale: if stopped { 0.0 } else { scale },
            safety_m: safety,
            stopped,
            approached,
            min_distance_m: current.iter().copied().fold(f64::INFINITY, f64::min),
        }
    }
}

/// A remembered point's own terms of the separation distance at one instant: how much
/// nearer it may have come since it was seen ([`Perception::growth`]), what an unseen link
/// attached there may occupy ([`Perception::unseen`]) and its position's uncertainty `Z_d`.
#[derive(Debug, Clone, Copy)]
struct PointTerms {
    growth: f64,
    unseen: f64,
    uncertainty: f64,
}

/// The approach speed of what one sensor sees (m/s, ≥ 0): the least-squares closing rate
/// of its echoes `h` (oldest first) less the sensor's own motion along `axis`, over the echoes
/// since the last leap of the range (by more than `jump_m_s` allows, with 4σ of noise: a
/// new surface in the cone, [`SURFACE_JUMP_M_S`]) — or over all of them when the range leapt
/// toward the sensor twice (one surface coming faster than `jump_m_s`). `None` with fewer
/// than three echoes to fit.
fn approach_rate(
    h: &[EchoRecord],
    axis: &Vector3<f64>,
    jump_m_s: f64,
    sigma_m: f64,
) -> Option<f64> {
    let mut start = 0;
    let mut toward = 0;
    for (i, w) in h.windows(2).enumerate() {
        let (a, b) = (&w[0], &w[1]);
        // The range change the other surface made: what the sensor's motion does not explain.
        let closing = (a.1 - b.1) - (b.2 - a.2).dot(axis);
        if closing.abs() > jump_m_s * (b.0 - a.0) + 4.0 * sigma_m {
            start = i + 1;
            toward += usize::from(closing > 0.0);
        }
    }
    let seg = if toward >= 2 { h } else { &h[start..] };
    if seg.len() < 3 {
        return None;
    }
    let m = seg.len() as f64;
    let tm = seg.iter().map(|e| e.0).sum::<f64>() / m;
    let rm = seg.iter().map(|e| e.1).sum::<f64>() / m;
    let (mut num, mut den) = (0.0, 0.0);
    for e in seg {
        num += (e.0 - tm) * (e.1 - rm);
        den += (e.0 - tm) * (e.0 - tm);
    }
    let closing = -num / den.max(1e-12);
    let (first, last) = (seg[0], seg[seg.len() - 1]);
    let own = (last.2 - first.2).dot(axis) / (last.0 - first.0).max(1e-9);
    Some((closing - own).clamp(0.0, 2.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Echoes 50 ms apart of a sensor on the x axis moving along it at `own` m/s, with the
    /// ranges given.
    fn echoes(ranges: &[f64], own: f64) -> Vec<EchoRecord> {
        ranges
            .iter()
            .enumerate()
            .map(|(i, &r)| {
                let t = 0.05 * i as f64;
                (t, r, Point3::new(own * t, 0.0, 0.0), Vector3::x())
            })
            .collect()
    }

    const SIGMA: f64 = 0.003;

    #[test]
    fn a_steady_approach_is_its_rate_less_the_sensors_own() {
        // The surface closes at 0.3 m/s, the sensor moves toward it at 0.1 m/s: 0.2 m/s its own.
        let h = echoes(&[0.40, 0.385, 0.37, 0.355, 0.34], 0.1);
        let v = approach_rate(&h, &Vector3::x(), 1.0, SIGMA).unwrap();
        assert!((v - 0.2).abs() < 1e-9, "{v}");
        // Receding reads as 0, not negative.
        let h = echoes(&[0.30, 0.31, 0.32], 0.0);
        assert_eq!(approach_rate(&h, &Vector3::x(), 1.0, SIGMA), Some(0.0));
    }

    #[test]
    fn a_leap_to_a_nearer_standing_surface_is_no_approach() {
        // 0.40 m, then a nearer link enters the cone at 0.20 m and stands: fitted across the
        // leap this reads ≈ 1 m/s; since the leap, 0.
        let h = echoes(&[0.40, 0.40, 0.20, 0.20, 0.20], 0.0);
        let across = approach_rate(&h, &Vector3::x(), f64::INFINITY, SIGMA).unwrap();
        assert!(across > 0.8, "{across}");
        let since = approach_rate(&h, &Vector3::x(), 1.0, SIGMA).unwrap();
        assert!(since.abs() < 1e-9, "{since}");
        // Too few echoes since the leap: no rate (the caller assumes one).
        let h = echoes(&[0.40, 0.40, 0.20, 0.20], 0.0);
        assert_eq!(approach_rate(&h, &Vector3::x(), 1.0, SIGMA), None);
    }

    #[test]
    fn a_surface_faster_than_the_leap_bound_is_still_seen_coming() {
        // 1.6 m/s: every step is a "leap" (8 cm > 5 cm + 4σ); two leaps toward the sensor are
        // one surface coming, fitted over the whole window.
        let h = echoes(&[0.50, 0.42, 0.34, 0.26], 0.0);
        let v = approach_rate(&h, &Vector3::x(), 1.0, SIGMA).unwrap();
        assert!((v - 1.6).abs() < 1e-9, "{v}");
    }

    #[test]
    fn the_sensors_own_motion_is_no_leap() {
        // The sensor closes on a standing surface at 1.5 m/s: the range falls 7.5 cm a step,
        // all of it the sensor's; no leap, and no approach.
        let h = echoes(&[0.50, 0.425, 0.35, 0.275], 1.5);
        let v = approach_rate(&h, &Vector3::x(), 1.0, SIGMA).unwrap();
        assert!(v.abs() < 1e-9, "{v}");
    }
}
