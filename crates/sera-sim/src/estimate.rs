//! An estimate of arm_1 from arm_2's range readings: a particle filter over arm_1's joints.
//!
//! The sensed points the controller keeps ([`crate::perception`]) say where *a surface* of
//! arm_1 is; they say nothing of the parts no cone heard, and the contacts the sensors
//! leave are exactly those: arm_1's wrist, unheard, swinging in beside a forearm that was.
//! But arm_2 knows more than points (SPEC, "Perception"): the scene file holds arm_1's URDF,
//! base pose and joint and speed limits. An echo is a surface of *that* arm at a known range
//! inside a known cone; a silent cone is free of it; between readings each joint moves at
//! most its speed limit. Each particle is one configuration of arm_1 (with a joint
//! velocity); a reading weighs it by how well the sensor's answer *for that configuration*
//! — the same nearest-surface-in-the-cone measurement the sensor makes, computed on the
//! known model — matches what was read.
//!
//! Why a particle filter: the set of arm_1 configurations consistent with a handful of
//! echoes is not one blob (a wrist seen from one side may be turned either way), and a
//! single optimised configuration would pick one branch and lose the other silently. The
//! particles keep every branch the readings allow; the volume they sweep, inflated by
//! [`EstimatorSettings::inflate_m`], is what arm_1 may occupy. A share of the particles is
//! redrawn from the prior at every resampling, so an estimate that has lost arm_1 finds it
//! again. It is general: nothing in it knows which robot arm_1 is.

use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use sera_scene::{Owner, PairMask, QueryContext, Scene, OTHER};
use sera_sensors::{Echo, Reading, Sensor, SensorSite, Status, TargetFilter};
use serde::{Deserialize, Serialize};

use crate::arm1::JOINT_SPEED;

/// The filter's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EstimatorSettings {
    /// Particles (configurations of arm_1) kept.
    pub particles: usize,
    /// arm_1's joint speed limit (rad/s; SPEC: 1.0).
    pub speed_rad_s: f64,
    /// Chance per second that a joint's velocity changes outright (a new target, a stop).
    pub switch_per_s: f64,
    /// The width of a range's likelihood beyond the sensor's own noise (m): what the model's
    /// shapes and the particles' spacing leave unexplained.
    pub model_sigma_m: f64,
    /// Chance that a cone which should hear arm_1 reads nothing (or something else).
    pub p_miss: f64,
    /// Chance of an echo no configuration explains (a reflection, a fault).
    pub p_false: f64,
    /// Share of the particles redrawn from the prior at each resampling.
    pub fresh: f64,
    /// Joint noise added to resampled particles (rad).
    pub roughen_rad: f64,
    /// Each joint's random walk beside its velocity (rad per √s): what lets the particles
    /// follow a motion none of them had.
    pub diffuse_rad: f64,
    /// The readings' log likelihood is multiplied by this (≤ 1): 42 sharp readings at once
    /// would leave one particle standing, and a cloud of copies of one guess is sure of
    /// itself and wrong.
    pub temper: f64,
    /// Share of the weight the estimated volume keeps (the heaviest particles first).
    pub confidence: f64,
    /// Each kept particle's links grown by this to form the volume (m).
    pub inflate_m: f64,
    /// ... and by this many times the spread of the link's position over the particles
    /// (the weighted root-mean-square distance from its mean): a link the readings pin
    /// down keeps a tight volume, one they leave open a wide one.
    pub spread_k: f64,
    /// Seed of the filter's own randomness (same seed, same readings → same estimate).
    pub seed: u64,
}

impl Default for EstimatorSettings {
    fn default() -> Self {
        Self {
            particles: 400,
            speed_rad_s: JOINT_SPEED,
            switch_per_s: 1.0,
            model_sigma_m: 0.015,
            p_miss: 0.1,
            p_false: 0.02,
            fresh: 0.02,
            roughen_rad: 0.01,
            diffuse_rad: 0.3,
            temper: 0.3,
            confidence: 0.99,
            inflate_m: 0.03,
            spread_k: 1.0,
            seed: 0,
        }
    }
}

/// Counters of a filter's life.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EstimatorStats {
    /// Sets of readings taken in.
    pub updates: usize,
    /// Resamplings.
    pub resamples: usize,
    /// Updates after which no particle explained the readings at all (every weight below
    /// the floor): the estimate was lost and drawn again from the prior.
    pub lost: usize,
}

/// A particle filter over arm_1's configuration (see the module's documentation).
#[derive(Debug, Clone)]
pub struct Arm1Estimator {
    scene: Arc<Scene>,
    sites: Vec<SensorSite>,
    model: Sensor,
    bundle: Vec<Vector3<f64>>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    q: Vec<Vec<f64>>,
    v: Vec<Vec<f64>>,
    /// Normalised weights.
    w: Vec<f64>,
    rng: ChaCha8Rng,
    t: Option<f64>,
    /// When the particles were last drawn from the prior and weighed by readings since
    /// (the first update after a draw; `None` before it).
    drawn_at: Option<f64>,
    /// Per link of arm_1, the spread of its position over the particles at the last update
    /// (m).
    spread: Vec<f64>,
    /// Per link of arm_1, a point at the far side of its largest body (link frame): the
    /// origin reflected through the body's centre. A link turned about its origin moves
    /// there most; its spread is measured at the origin and at this point.
    far: Vec<Option<Point3<f64>>>,
    /// arm_1's bodies (indices into the scene's).
    arm1_bodies: Vec<usize>,
    /// arm_1's links that have bodies (link indices).
    link_bodies: Vec<usize>,
    /// Sites that share a mount (the zones of one multi-zone package): per package, its
    /// sites, its axis in the link frame and the half angle of a cone around it that holds
    /// every one of its cones (see [`packages`]).
    packages: Vec<Package>,
    /// Per site, its package.
    package_of: Vec<usize>,
    /// Too few particles carry the weight: resample before the next readings.
    resample_due: bool,
    /// The settings.
    pub settings: EstimatorSettings,
    /// Counters.
    pub stats: EstimatorStats,
}

/// What a sensor hears of the known geometry: arm_2 itself and the table.
const KNOWN: TargetFilter = TargetFilter {
    own_arm: true,
    other_arms: false,
    statics: true,
};

impl Arm1Estimator {
    /// A filter of arm_1 ([`OTHER`]) of the two-arm `scene`, read through `sites` on arm_2
    /// (`sera_scene::ADAPTIVE`), each a `model`; particles drawn from the prior (anywhere within
    /// arm_1's joint limits).
    pub fn new(
        scene: Arc<Scene>,
        sites: Vec<SensorSite>,
        model: Sensor,
        settings: EstimatorSettings,
    ) -> Self {
        let (lower, upper) = scene.arms[OTHER].robot.dof_limits().into_iter().unzip();
        let bundle = model.bundle();
        let mut far: Vec<Option<(f64, Point3<f64>)>> =
            vec![None; scene.arms[OTHER].robot.links.len()];
        for b in &scene.bodies {
            if let Owner::Arm { arm: OTHER, link } = b.owner {
                let c = b.frame_from_shape * b.sphere_center;
                if far[link.0].is_none_or(|(r, _)| b.sphere_radius > r) {
                    far[link.0] = Some((b.sphere_radius, Point3::from(c.coords * 2.0)));
                }
            }
        }
        let far = far.into_iter().map(|f| f.map(|(_, p)| p)).collect();
        let (packages, package_of) = packages(&sites, model.half_angle_rad());
        let by_link = bodies_by_link(&scene);
        let link_bodies = by_link.iter().map(|(l, _)| *l).collect();
        let arm1_bodies = by_link.into_iter().flat_map(|(_, b)| b).collect();
        let mut e = Self {
            scene,
            sites,
            model,
            bundle,
            lower,
            upper,
            q: Vec::new(),
            v: Vec::new(),
            w: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
            t: None,
            drawn_at: None,
            spread: Vec::new(),
            far,
            arm1_bodies,
            link_bodies,
            packages,
            package_of,
            resample_due: false,
            settings,
            stats: EstimatorStats::default(),
        };
        e.redraw_all();
        e
    }

    /// The particles: configurations of arm_1 and their normalised weights.
    pub fn particles(&self) -> impl Iterator<Item = (&[f64], f64)> {
        self.q.iter().map(Vec::as_slice).zip(self.w.iter().copied())
    }

    /// The weighted mean configuration (joint by joint).
    pub fn mean(&self) -> Vec<f64> {
        self.weighted_mean(&self.q)
    }

    /// The weight-averaged row of `rows` (one per particle), joint by joint.
    fn weighted_mean(&self, rows: &[Vec<f64>]) -> Vec<f64> {
        let mut m = vec![0.0; self.lower.len()];
        for (row, w) in rows.iter().zip(&self.w) {
            for (a, b) in m.iter_mut().zip(row) {
                *a += w * b;
            }
        }
        m
    }

    /// The particles the volume is made of: the heaviest ones, until they hold
    /// [`EstimatorSettings::confidence`] of the weight (indices, heaviest first).
    pub fn kept(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.q.len()).collect();
        idx.sort_by(|&a, &b| self.w[b].total_cmp(&self.w[a]).then(a.cmp(&b)));
        let mut sum = 0.0;
        let mut out = Vec::new();
        for i in idx {
            if sum >= self.settings.confidence {
                break;
            }
            sum += self.w[i];
            out.push(i);
        }
        out
    }

    /// The configurations of [`Self::kept`]: what the volume is made of.
    pub fn volume(&self) -> Vec<Vec<f64>> {
        self.kept().into_iter().map(|i| self.q[i].clone()).collect()
    }

    /// How much each link of arm_1 (by link index) is grown in the volume (m):
    /// [`EstimatorSettings::inflate_m`] and [`EstimatorSettings::spread_k`] times its spread.
    pub fn growth(&self) -> Vec<f64> {
        let n = self.scene.arms[OTHER].robot.links.len();
        (0..n)
            .map(|l| {
                self.settings.inflate_m
                    + self.settings.spread_k * self.spread.get(l).copied().unwrap_or(0.0)
            })
            .collect()
    }

    /// Is every link of arm_1 (with bodies) pinned down: spread over the particles by at
    /// most `max_spread_m`? (Not before the first readings.) When it is, the estimate can
    /// stand for arm_1 as one configuration grown by [`Self::pad`]; when not, the readings
    /// leave some link open and the echoes alone are what is known of it.
    pub fn confident(&self, max_spread_m: f64) -> bool {
        self.stats.updates > 0
            && !self.spread.is_empty()
            && self
                .link_bodies
                .iter()
                .all(|&l| self.spread.get(l).is_some_and(|&s| s <= max_spread_m))
    }

    /// How much a link of the mean configuration ([`Self::mean`]) must be grown to hold the
    /// estimate (m): the largest of [`Self::growth`] over arm_1's links with bodies.
    ///
    /// (A pad that holds every kept particle — the farthest any kept particle's link origin
    /// or far point lies from the mean's, plus the inflation — was measured in its place: on
    /// the tuning seeds with the multi-zone skin it held the truth as often (all misses of
    /// both came in the first 0.3 s after a draw) but its margins, larger and noisier, left
    /// 10 of 40 episodes in a timeout, against none with this one.)
    pub fn pad(&self) -> f64 {
        let g = self.growth();
        self.link_bodies
            .iter()
            .map(|&l| g.get(l).copied().unwrap_or(0.0))
            .fold(0.0, f64::max)
    }

    /// How long the particles have been weighed by readings since they were last drawn from
    /// the prior (s; 0 before the first readings and right after the estimate was lost): a
    /// cloud fresh from the prior collapses onto *a* configuration within a few readings,
    /// not yet the true one (with the multi-zone skin every stand-in miss in the tuning
    /// episodes was in the first 0.3 s).
    pub fn age(&self) -> f64 {
        match (self.drawn_at, self.t) {
            (Some(d), Some(t)) => t - d,
            _ => 0.0,
        }
    }

    /// The weighted mean joint velocity of the particles (rad/s).
    pub fn mean_velocity(&self) -> Vec<f64> {
        self.weighted_mean(&self.v)
    }

    /// The weighted mean joint velocity of the particles ([`Self::mean_velocity`]) and each
    /// joint's weighted standard deviation around it (rad/s): how far they disagree on how
    /// arm_1 moves.
    pub fn velocity_moments(&self) -> (Vec<f64>, Vec<f64>) {
        let m = self.mean_velocity();
        let mut s = vec![0.0; m.len()];
        for (row, w) in self.v.iter().zip(&self.w) {
            for ((a, b), c) in s.iter_mut().zip(row).zip(&m) {
                *a += w * (b - c) * (b - c);
            }
        }
        (m, s.into_iter().map(f64::sqrt).collect())
    }

    /// The configuration of particle `i`.
    pub fn particle(&self, i: usize) -> &[f64] {
        &self.q[i]
    }

    /// The effective number of particles (1 / Σ w²).
    pub fn effective(&self) -> f64 {
        1.0 / self.w.iter().map(|w| w * w).sum::<f64>().max(1e-300)
    }

    fn prior_draw(&mut self) -> (Vec<f64>, Vec<f64>) {
        let q = self
            .lower
            .iter()
            .zip(&self.upper)
            .map(|(&lo, &hi)| self.rng.random_range(lo..=hi))
            .collect();
        (q, vec![0.0; self.lower.len()])
    }

    fn redraw_all(&mut self) {
        let n = self.settings.particles.max(1);
        self.q.clear();
        self.v.clear();
        for _ in 0..n {
            let (q, v) = self.prior_draw();
            self.q.push(q);
            self.v.push(v);
        }
        self.w = vec![1.0 / n as f64; n];
        // Drawn from the prior: its age starts again at the next readings.
        self.drawn_at = None;
    }

    /// Moves every particle `dt` seconds on: each joint keeps its velocity, or (at
    /// [`EstimatorSettings::switch_per_s`]) takes a new one within the speed limit; joints
    /// stop at their limits.
    fn predict(&mut self, dt: f64) {
        if dt <= 0.0 {
            return;
        }
        let vmax = self.settings.speed_rad_s;
        let p_switch = (self.settings.switch_per_s * dt).min(1.0);
        let walk = self.settings.diffuse_rad * dt.sqrt();
        for (q, v) in self.q.iter_mut().zip(self.v.iter_mut()) {
            for j in 0..q.len() {
                if self.rng.random::<f64>() < p_switch {
                    // A stop as often as any one speed: arm_1 stands at its targets.
                    v[j] = if self.rng.random::<f64>() < 0.3 {
                        0.0
                    } else {
                        self.rng.random_range(-vmax..=vmax)
                    };
                }
                let z: f64 = StandardNormal.sample(&mut self.rng);
                let x = q[j] + v[j] * dt + walk * z;
                q[j] = x.clamp(self.lower[j], self.upper[j]);
                if q[j] != x {
                    v[j] = 0.0;
                }
            }
        }
    }

    /// Takes in one set of readings made at `t` with arm_2 at `q2`: the particles move on to
    /// `t`, are weighed by the readings, and resampled when too few carry the weight.
    /// Dropouts and stuck readings say nothing and are skipped. Returns how many of the
    /// readings the known geometry does not explain (echoes of arm_1).
    pub fn update(&mut self, t: f64, q2: &[f64], readings: &[Reading]) -> usize {
        let dt = self.t.map_or(0.0, |t0| t - t0);
        self.t = Some(t);
        self.drawn_at.get_or_insert(t);
        // Resampled only now, when new readings come: until then the weights are the last
        // readings' and the volume is theirs (freshly drawn particles, weighed by nothing
        // yet, would be part of it).
        if self.resample_due {
            self.resample_due = false;
            self.resample();
        }
        self.predict(dt);
        let used: Vec<&Reading> = readings
            .iter()
            .filter(|r| {
                matches!(
                    r.status,
                    Status::Echo | Status::NoEcho | Status::BelowMinRange
                ) && r.sensor < self.sites.len()
            })
            .collect();
        if used.is_empty() {
            return 0;
        }
        self.stats.updates += 1;
        let scene = self.scene.clone();
        let mut ctx = QueryContext::new(&scene);
        // What each sensor reads of the known geometry (arm_2 itself, the table): the same
        // for every particle.
        ctx.set_configuration(&[&self.q[0], q2]);
        let known: Vec<Echo> = used
            .iter()
            .map(|r| self.cone(&ctx, r.sensor, KNOWN))
            .collect();
        // Readings the known geometry does not explain (perception's own rule): arm_1.
        let heard = used
            .iter()
            .zip(&known)
            .filter(|(r, &k)| {
                let range = match (r.status, r.range_m) {
                    (Status::Echo, Some(m)) => m,
                    (Status::BelowMinRange, _) => self.model.min_range_m(),
                    _ => return false,
                };
                !crate::perception::explains(&*self.model, k, r.status, range)
            })
            .count();
        // Each cone once (arm_2's pose is known): apex and axis, for a cheap test of whether
        // a particle's arm_1 can reach into it at all.
        let cones: Vec<(Point3<f64>, Vector3<f64>)> = used
            .iter()
            .map(|r| {
                let site = &self.sites[r.sensor];
                let pose = ctx.link_poses(site.arm)[site.link.0] * site.link_from_sensor;
                (
                    Point3::from(pose.translation.vector),
                    pose.rotation * Vector3::x(),
                )
            })
            .collect();
        let (sin_a, cos_a) = self.model.half_angle_rad().sin_cos();
        // Each package's cone in the world, for the sites sharing a mount: a sphere outside
        // it is outside every one of its zones.
        let package_cones: Vec<(Point3<f64>, Vector3<f64>, f64, f64)> = self
            .packages
            .iter()
            .map(|pk| {
                let site = &self.sites[pk.first];
                let pose = ctx.link_poses(site.arm)[site.link.0] * site.link_from_sensor;
                let (sin_p, cos_p) = pk.half_angle_rad.sin_cos();
                (
                    Point3::from(pose.translation.vector),
                    ctx.link_poses(site.arm)[site.link.0].rotation * pk.axis_in_link,
                    sin_p,
                    cos_p,
                )
            })
            .collect();
        let mut package_hit: Vec<Option<bool>> = vec![None; self.packages.len()];
        let max_range = self.model.max_range_m();
        let mut spheres: Vec<(Point3<f64>, f64)> = Vec::with_capacity(self.arm1_bodies.len());
        let mut logw: Vec<f64> = Vec::with_capacity(self.q.len());
        let mut best_l = f64::NEG_INFINITY;
        // Per particle, per link: its origin and far point in the world.
        let mut origins: Vec<Vec<(Vector3<f64>, Vector3<f64>)>> = Vec::with_capacity(self.q.len());
        for i in 0..self.q.len() {
            ctx.set_configuration(&[&self.q[i], q2]);
            origins.push(
                ctx.link_poses(OTHER)
                    .iter()
                    .zip(&self.far)
                    .map(|(p, f)| {
                        let o = p.translation.vector;
                        (o, f.map_or(o, |f| (p * f).coords))
                    })
                    .collect(),
            );
            // A configuration inside arm_2 is none arm_1 can be in.
            let mut l = if ctx.in_collision_current(PairMask::ARM_ARM) {
                -50.0
            } else {
                0.0
            };
            spheres.clear();
            spheres.extend(self.arm1_bodies.iter().map(|&b| {
                let body = &scene.bodies[b];
                (ctx.body_pose(b) * body.sphere_center, body.sphere_radius)
            }));
            package_hit.iter_mut().for_each(|h| *h = None);
            for ((r, k), (apex, axis)) in used.iter().zip(&known).zip(&cones) {
                let pk = self.package_of[r.sensor];
                let in_package = !self.packages[pk].cull || {
                    let (p_apex, p_axis, sin_p, cos_p) = &package_cones[pk];
                    *package_hit[pk].get_or_insert_with(|| {
                        spheres.iter().any(|(c, rad)| {
                            sphere_meets_cone(c, *rad, p_apex, p_axis, *sin_p, *cos_p, max_range)
                        })
                    })
                };
                let reaches = in_package
                    && spheres.iter().any(|(c, rad)| {
                        sphere_meets_cone(c, *rad, apex, axis, sin_a, cos_a, max_range)
                    });
                let arm1 = if reaches {
                    self.cone(&ctx, r.sensor, TargetFilter::OTHER_ARMS)
                } else {
                    Echo::NoEcho
                };
                l += self.log_likelihood(r, nearer(*k, arm1));
            }
            best_l = best_l.max(l);
            logw.push(self.w[i].max(1e-300).ln() + self.settings.temper * l);
        }
        // Lost: not one particle explains the readings better than if every reading had
        // missed (an echo nothing explains counts worse than a miss).
        if best_l < used.len() as f64 * self.settings.p_miss.ln() {
            self.stats.lost += 1;
            self.redraw_all();
            return heard;
        }
        let best = logw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let n = self.q.len();
        let mut sum = 0.0;
        for (w, l) in self.w.iter_mut().zip(&logw) {
            *w = (l - best).exp();
            sum += *w;
        }
        for w in &mut self.w {
            *w /= sum;
        }
        let links = origins.first().map_or(0, Vec::len);
        let rms = |far: bool, l: usize| {
            let pick = |o: &(Vector3<f64>, Vector3<f64>)| if far { o.1 } else { o.0 };
            let mean: Vector3<f64> = origins
                .iter()
                .zip(&self.w)
                .map(|(o, w)| pick(&o[l]) * *w)
                .sum();
            origins
                .iter()
                .zip(&self.w)
                .map(|(o, w)| w * (pick(&o[l]) - mean).norm_squared())
                .sum::<f64>()
                .sqrt()
        };
        self.spread = (0..links)
            .map(|l| rms(false, l).max(rms(true, l)))
            .collect();
        if self.effective() < 0.5 * n as f64 {
            self.resample_due = true;
        }
        heard
    }

    /// The log likelihood of `readings` (arm_2 at `q2`) were arm_1 at `q1`: how well that
    /// configuration explains them (untempered).
    pub fn log_likelihood_of(&self, q1: &[f64], q2: &[f64], readings: &[Reading]) -> f64 {
        let scene = self.scene.clone();
        let mut ctx = QueryContext::new(&scene);
        ctx.set_configuration(&[q1, q2]);
        readings
            .iter()
            .filter(|r| r.sensor < self.sites.len())
            .map(|r| {
                let known = self.cone(&ctx, r.sensor, KNOWN);
                let arm1 = self.cone(&ctx, r.sensor, TargetFilter::OTHER_ARMS);
                self.log_likelihood(r, nearer(known, arm1))
            })
            .sum()
    }

    /// Systematic resampling; a share [`EstimatorSettings::fresh`] drawn from the prior
    /// instead, the rest roughened.
    fn resample(&mut self) {
        self.stats.resamples += 1;
        let n = self.q.len();
        let fresh = ((n as f64) * self.settings.fresh).round() as usize;
        let keep = n - fresh.min(n);
        let mut q = Vec::with_capacity(n);
        let mut v = Vec::with_capacity(n);
        let step = 1.0 / keep.max(1) as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut c = 0.0;
        let mut i = 0usize;
        for _ in 0..keep {
            while i + 1 < n && c + self.w[i] < u {
                c += self.w[i];
                i += 1;
            }
            let mut qi = self.q[i].clone();
            for (j, x) in qi.iter_mut().enumerate() {
                let z: f64 = StandardNormal.sample(&mut self.rng);
                *x = (*x + self.settings.roughen_rad * z).clamp(self.lower[j], self.upper[j]);
            }
            q.push(qi);
            v.push(self.v[i].clone());
            u += step;
        }
        self.q = q;
        self.v = v;
        for _ in keep..n {
            let (qf, vf) = self.prior_draw();
            self.q.push(qf);
            self.v.push(vf);
        }
        self.w = vec![1.0 / n as f64; n];
    }

    /// What sensor `s` would read of the bodies `filter` selects, at the context's
    /// configuration.
    fn cone(&self, ctx: &QueryContext, s: usize, filter: TargetFilter) -> Echo {
        self.model.echo(ctx, &self.sites[s], filter, &self.bundle)
    }

    /// The log likelihood of reading `r` when the sensor's noise-free answer is `expected`:
    /// a Gaussian about it (the sensor's noise and [`EstimatorSettings::model_sigma_m`]),
    /// with a floor for echoes nothing explains and for misses.
    fn log_likelihood(&self, r: &Reading, expected: Echo) -> f64 {
        let s = &self.settings;
        let max = self.model.max_range_m();
        let sigma = (self.model.noise_sigma_m().powi(2) + s.model_sigma_m.powi(2)).sqrt();
        let outlier = s.p_false / max;
        match (r.status, r.range_m, expected) {
            (Status::Echo, Some(m), Echo::Range(e)) => {
                let z = (m - e) / sigma;
                let g = (-0.5 * z * z).exp() / (sigma * (2.0 * std::f64::consts::PI).sqrt());
                ((1.0 - s.p_false) * g + outlier).ln()
            }
            (Status::Echo, _, Echo::BelowMinRange)
                if r.range_m
                    .is_some_and(|m| m <= self.model.min_range_m() + 3.0 * sigma) =>
            {
                0.0
            }
            (Status::Echo, _, _) => outlier.ln(),
            (Status::NoEcho, _, Echo::NoEcho) => (1.0 - s.p_false).ln(),
            (Status::NoEcho, _, _) => s.p_miss.ln(),
            (Status::BelowMinRange, _, Echo::BelowMinRange) => 0.0,
            (Status::BelowMinRange, _, _) => s.p_false.ln(),
            _ => 0.0,
        }
    }
}

/// Whether the sphere (`c`, `r`) reaches into the cone of apex `apex`, unit `axis` and
/// half angle α (`sin_a`, `cos_a`) within `range` of the apex. Conservative (a sphere it
/// keeps may still miss the cone's exact field): it only spares the exact query for bodies
/// that cannot be heard. No trigonometry: the distance from `c` to the cone's surface is
/// |d × u| cos α − (d · u) sin α where the surface is nearest, |d| past the apex.
fn sphere_meets_cone(
    c: &Point3<f64>,
    r: f64,
    apex: &Point3<f64>,
    axis: &Vector3<f64>,
    sin_a: f64,
    cos_a: f64,
    range: f64,
) -> bool {
    let d = c - apex;
    let dist = d.norm();
    if dist - r > range {
        return false;
    }
    if dist <= r {
        return true;
    }
    let along = d.dot(axis);
    let across = (d - axis * along).norm();
    // Inside the cone: the angle to the axis is at most α.
    if along * sin_a >= across * cos_a {
        return true;
    }
    // Beside it: the nearest point is on the surface line unless that lies behind the apex.
    let to_surface = across * cos_a - along * sin_a;
    if along * cos_a + across * sin_a > 0.0 {
        to_surface <= r
    } else {
        dist <= r
    }
}

/// Sites on one mount (one multi-zone package, or a lone sensor).
#[derive(Debug, Clone)]
struct Package {
    /// Its first site (the mount's pose is that site's translation).
    first: usize,
    /// Whether its cone culls: more than one site share the mount and the cone around them
    /// is narrower than a half space (else each site is tested alone).
    cull: bool,
    /// The mean of its sites' axes, in the link frame (unit).
    axis_in_link: Vector3<f64>,
    /// The half angle of the cone about `axis_in_link` that holds each site's cone of half
    /// angle α (rad): the largest angle from the axis to a site's axis, plus α (and a
    /// hair for rounding).
    half_angle_rad: f64,
}

/// The packages of `sites` (cones of half angle `alpha`): sites on the same link with the
/// same mount point form one; and per site, its package.
fn packages(sites: &[SensorSite], alpha: f64) -> (Vec<Package>, Vec<usize>) {
    let mut members: Vec<Vec<usize>> = Vec::new();
    let mut of = Vec::with_capacity(sites.len());
    for (i, s) in sites.iter().enumerate() {
        let same = members.iter().position(|m| {
            let f = &sites[m[0]];
            f.arm == s.arm
                && f.link == s.link
                && (f.link_from_sensor.translation.vector - s.link_from_sensor.translation.vector)
                    .norm()
                    < 1e-9
        });
        match same {
            Some(k) => {
                members[k].push(i);
                of.push(k);
            }
            None => {
                of.push(members.len());
                members.push(vec![i]);
            }
        }
    }
    let axis = |i: usize| sites[i].link_from_sensor.rotation * Vector3::x();
    let packages = members
        .iter()
        .map(|m| {
            let sum: Vector3<f64> = m.iter().map(|&i| axis(i)).sum();
            let axis_in_link = sum.try_normalize(1e-9).unwrap_or_else(|| axis(m[0]));
            let widest = m
                .iter()
                .map(|&i| axis(i).dot(&axis_in_link).clamp(-1.0, 1.0).acos())
                .fold(0.0, f64::max);
            let half_angle_rad = widest + alpha + 1e-6;
            Package {
                first: m[0],
                cull: m.len() > 1 && half_angle_rad < 80f64.to_radians(),
                axis_in_link,
                half_angle_rad,
            }
        })
        .collect();
    (packages, of)
}

/// The nearer of two answers of one cone (the blind zone nearest of all).
fn nearer(a: Echo, b: Echo) -> Echo {
    match (a, b) {
        (Echo::BelowMinRange, _) | (_, Echo::BelowMinRange) => Echo::BelowMinRange,
        (Echo::Range(x), Echo::Range(y)) => Echo::Range(x.min(y)),
        (Echo::Range(x), Echo::NoEcho) | (Echo::NoEcho, Echo::Range(x)) => Echo::Range(x),
        (Echo::NoEcho, Echo::NoEcho) => Echo::NoEcho,
    }
}

/// How well an estimate holds one link of arm_1 at its true configuration: whether every
/// sample point of the true link lies within `inflate_m` of the same link of some kept
/// particle, the distance from the estimate's mean link origin to the true one, and the
/// largest distance of a kept particle's link origin from the true one (how far the volume
/// reaches: its excess).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkScore {
    /// The link's name.
    pub link: String,
    /// The true link inside the estimated volume.
    pub contained: bool,
    /// |mean estimate's link origin − true link origin| (m).
    pub error_m: f64,
    /// The farthest kept particle's link origin from the true one (m).
    pub reach_m: f64,
}

/// Scores an estimate — the configurations its volume is made of (`kept`, each link `l`
/// grown by `growth[l]`) and its `mean` — against arm_1's true configuration `q1`, arm_2 at `q2`
/// (see [`LinkScore`]). Links without bodies are left out.
pub fn score(
    scene: &Scene,
    kept: &[Vec<f64>],
    mean: &[f64],
    growth: &[f64],
    q1: &[f64],
    q2: &[f64],
) -> Vec<LinkScore> {
    let mut truth = QueryContext::new(scene);
    truth.set_configuration(&[q1, q2]);
    let mut ctx = QueryContext::new(scene);
    let robot = &scene.arms[OTHER].robot;
    let by_link = bodies_by_link(scene);
    let errors = link_errors(scene, mean, q1, q2);
    let mut out: Vec<LinkScore> = by_link
        .iter()
        .zip(errors)
        .map(|((l, _), error_m)| LinkScore {
            link: robot.links[*l].name.clone(),
            contained: false,
            error_m,
            reach_m: 0.0,
        })
        .collect();
    // Per link, the true link's points not yet within some kept particle's link.
    let mut open: Vec<Vec<Point3<f64>>> = by_link
        .iter()
        .map(|(_, bodies)| {
            bodies
                .iter()
                .flat_map(|&b| body_samples(&truth, b))
                .collect()
        })
        .collect();
    for k1 in kept {
        ctx.set_configuration(&[k1, q2]);
        for (k, (l, bodies)) in by_link.iter().enumerate() {
            let o = ctx.link_poses(OTHER)[*l].translation.vector;
            let true_origin = truth.link_poses(OTHER)[*l].translation.vector;
            out[k].reach_m = out[k].reach_m.max((o - true_origin).norm());
            let g = growth.get(*l).copied().unwrap_or(0.0);
            open[k].retain(|p| bodies.iter().all(|&b| ctx.body_point_distance(b, p) > g));
        }
    }
    for (k, s) in out.iter_mut().enumerate() {
        s.contained = open[k].is_empty();
    }
    out
}

/// arm_1's links that have bodies, each with its bodies (indices into the scene's), in the
/// order of their first body: the order [`score`] and [`link_errors`] report links in.
pub fn bodies_by_link(scene: &Scene) -> Vec<(usize, Vec<usize>)> {
    let mut by_link: Vec<(usize, Vec<usize>)> = Vec::new();
    for (i, b) in scene.bodies.iter().enumerate() {
        if let Owner::Arm { arm: OTHER, link } = b.owner {
            match by_link.iter_mut().find(|(l, _)| *l == link.0) {
                Some((_, v)) => v.push(i),
                None => by_link.push((link.0, vec![i])),
            }
        }
    }
    by_link
}

/// Per link of arm_1 with bodies (in [`score`]'s order), the distance from its origin at
/// the estimate `q_est` to its origin at the truth `q1` (arm_2 at `q2`) (m).
pub fn link_errors(scene: &Scene, q_est: &[f64], q1: &[f64], q2: &[f64]) -> Vec<f64> {
    let mut a = QueryContext::new(scene);
    a.set_configuration(&[q_est, q2]);
    let mut b = QueryContext::new(scene);
    b.set_configuration(&[q1, q2]);
    bodies_by_link(scene)
        .iter()
        .map(|&(l, _)| {
            (a.link_poses(OTHER)[l].translation.vector - b.link_poses(OTHER)[l].translation.vector)
                .norm()
        })
        .collect()
}

/// Points on body `b` at the context's configuration: for a cuboid its corners, edge
/// midpoints and face centres; else its bounding sphere's centre and six points of the
/// sphere pulled onto the body.
fn body_samples(ctx: &QueryContext, b: usize) -> Vec<Point3<f64>> {
    let body = &ctx.scene().bodies[b];
    let pose = ctx.body_pose(b);
    if let Some(c) = &body.cuboid {
        let h = c.half_extents;
        let mut v = Vec::with_capacity(26);
        for x in [-1.0, 0.0, 1.0] {
            for y in [-1.0, 0.0, 1.0] {
                for z in [-1.0, 0.0, 1.0] {
                    if x == 0.0 && y == 0.0 && z == 0.0 {
                        continue;
                    }
                    v.push(pose * Point3::new(x * h.x, y * h.y, z * h.z));
                }
            }
        }
        v
    } else {
        let c = pose * body.sphere_center;
        let r = body.sphere_radius;
        let mut v = vec![c];
        for d in [
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
        ] {
            let p = c + d * r;
            v.push(body.shape.project_point(pose, &p, true).point);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against a brute-force answer: a sphere meets the cone when one of many points of it
    /// (sampled densely on and in it) lies in the cone within range.
    #[test]
    fn the_sphere_test_keeps_every_sphere_that_reaches_into_the_cone() {
        use rand::{Rng, SeedableRng};
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let alpha: f64 = 7.5f64.to_radians();
        let (sin_a, cos_a) = alpha.sin_cos();
        let apex = Point3::origin();
        let axis = Vector3::x();
        let mut kept_by_brute = 0;
        for _ in 0..3000 {
            let c = Point3::new(
                rng.random_range(-0.5..1.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
            );
            let r = rng.random_range(0.005..0.2);
            let brute = (0..400).any(|_| {
                let v = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0f64..1.0),
                );
                let p = c + v.normalize() * r * rng.random_range(0.0f64..1.0).cbrt();
                let d = p - apex;
                d.norm() <= 1.0 && d.dot(&axis) >= d.norm() * cos_a
            });
            let fast = sphere_meets_cone(&c, r, &apex, &axis, sin_a, cos_a, 1.0);
            if brute {
                kept_by_brute += 1;
                assert!(
                    fast,
                    "sphere at {c:?} r {r} reaches into the cone but was culled"
                );
            }
            // Far from the cone it culls.
            let d = c - apex;
            let angle = (d.dot(&axis) / d.norm()).acos();
            if d.norm() > r && angle - (r / d.norm()).asin() > alpha + 0.01 {
                assert!(
                    !fast,
                    "sphere at {c:?} r {r} is outside the cone but was kept"
                );
            }
        }
        assert!(kept_by_brute > 100);
    }

    /// Lone sensors are packages of one that do not cull; the zones of a multi-zone package
    /// share one, whose cone holds every zone's (each zone's cone edge, in every direction,
    /// lies within the package's half angle).
    #[test]
    fn zones_on_one_mount_form_a_package_whose_cone_holds_theirs() {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let faces = sera_sensors::face_centre_sites(&scene, 1);
        let (lone, of) = packages(&faces, 7.5f64.to_radians());
        assert_eq!(lone.len(), faces.len());
        assert!(lone.iter().all(|p| !p.cull));
        assert_eq!(of, (0..faces.len()).collect::<Vec<_>>());
        let zones = sera_sensors::multizone::zone_sites(&faces, 4);
        let alpha =
            sera_sensors::RangeSensor::half_angle_rad(&sera_sensors::multizone::zone_model(4));
        let (pk, of) = packages(&zones, alpha);
        assert_eq!(pk.len(), faces.len());
        assert!(pk.iter().all(|p| p.cull));
        for (i, z) in zones.iter().enumerate() {
            let p = &pk[of[i]];
            assert_eq!(of[i], i / 16);
            let axis = z.link_from_sensor.rotation * Vector3::x();
            let side = axis.cross(&Vector3::new(0.3, 0.5, 0.7)).normalize();
            for k in 0..12 {
                let turn = nalgebra::UnitQuaternion::from_axis_angle(
                    &nalgebra::Unit::new_normalize(axis),
                    std::f64::consts::TAU * k as f64 / 12.0,
                );
                let tilt = nalgebra::UnitQuaternion::from_axis_angle(
                    &nalgebra::Unit::new_normalize(turn * side),
                    alpha,
                );
                let edge = tilt * axis;
                let off = edge.dot(&p.axis_in_link).clamp(-1.0, 1.0).acos();
                assert!(
                    off <= p.half_angle_rad,
                    "zone {i}: {off} > {}",
                    p.half_angle_rad
                );
            }
        }
    }

    #[test]
    fn nearer_takes_the_nearest_answer() {
        assert_eq!(nearer(Echo::Range(0.3), Echo::Range(0.2)), Echo::Range(0.2));
        assert_eq!(nearer(Echo::NoEcho, Echo::Range(0.2)), Echo::Range(0.2));
        assert_eq!(nearer(Echo::NoEcho, Echo::NoEcho), Echo::NoEcho);
        assert_eq!(
            nearer(Echo::Range(0.3), Echo::BelowMinRange),
            Echo::BelowMinRange
        );
    }
}
