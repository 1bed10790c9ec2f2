//! Stochastic synchronous motion of both arms → labelled samples.
//!
//! # What one sample is
//! One row is the state of both arms at one instant of a *motion*: both arms start at the
//! same time from collision-free random configurations and move in straight joint-space
//! lines toward their own targets at `joint_speed_rad_s` (each arm's slowest joint sets its
//! duration; an arm that arrives first waits). States are recorded every `sample_period_s`
//! from t = 0 to the later arrival. A row holds:
//!
//! * `motion`, `step`, `t_s` — which motion, which sample of it, its time;
//! * `<arm>_<joint>` — every joint of every arm (arm_1's six, then arm_2's six);
//! * `flag` — the paper's I_F: **1 safe, 0 collided** (arm_1 and arm_2 touch or overlap);
//! * `clearance_m` (≥ 0, 0 when colliding) and `signed_distance_m` (< 0: penetration depth)
//!   between the arms;
//! * `contact_link`, `contact_x/y/z`, `contact_link_x/y/z` — the contact point (colliding
//!   rows) or closest point (safe rows) **on arm_2**, in world coordinates and in that link's
//!   own frame (paper eq. 1); `other_link`, `other_*` — the same on arm_1;
//! * `env_contact` — either arm touches the table or itself in this state (kept, flagged:
//!   filter it out for training if wanted).
//!
//! Motions continue through contact, so the colliding region of the joint space is
//! sampled, not only its boundary.
//!
//! # Steering the share of colliding samples
//! Uniformly random motions rarely make the arms meet. With probability
//! `conflict_probability` a motion's two targets are instead drawn near one common point
//! of the shared touch frame (SPEC.md: 0.40 × 0.60 m between the bases, 0.05–0.30 m above
//! the table), each reached by IK; the arms then converge and collide in a large share of
//! those motions. The run's report and `meta.json` give the resulting ratio.
//!
//! # Determinism
//! The dataset is cut into chunks of `chunk_rows` rows; chunk `k` draws from its own
//! ChaCha8 stream `(seed, k)` and always has the same rows, so threads, shards and resumed
//! runs all produce the same bytes.

use nalgebra::{Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_robot::{IkSettings, IkSolver, IkTarget};
use sera_scene::{PairMask, QueryContext, Scene, TaskRegion, ADAPTIVE, OTHER};

use crate::error::DatasetError;
use crate::spec::DatasetSpec;
use crate::table::{Column, ColumnData, ColumnType, Table};

/// The columns of a dataset of `scene`, in order.
pub fn schema(scene: &Scene) -> Vec<(String, ColumnType)> {
    let mut cols = vec![
        ("motion".to_owned(), ColumnType::I64),
        ("step".to_owned(), ColumnType::I32),
        ("t_s".to_owned(), ColumnType::F64),
    ];
    for arm in &scene.arms {
        for j in arm.robot.dof_names() {
            cols.push((format!("{}_{}", arm.name, j), ColumnType::F64));
        }
    }
    cols.push(("flag".into(), ColumnType::I32));
    cols.push(("clearance_m".into(), ColumnType::F64));
    cols.push(("signed_distance_m".into(), ColumnType::F64));
    cols.push(("env_contact".into(), ColumnType::Bool));
    for side in ["contact", "other"] {
        cols.push((format!("{side}_link"), ColumnType::Str));
        for c in ["x", "y", "z"] {
            cols.push((format!("{side}_{c}"), ColumnType::F64));
        }
        for c in ["x", "y", "z"] {
            cols.push((format!("{side}_link_{c}"), ColumnType::F64));
        }
    }
    cols
}

/// Typed row buffers, turned into a [`Table`] at the end of a chunk.
#[derive(Default)]
struct Rows {
    motion: Vec<i64>,
    step: Vec<i32>,
    t: Vec<f64>,
    joints: Vec<Vec<f64>>,
    flag: Vec<i32>,
    clearance: Vec<f64>,
    signed: Vec<f64>,
    env: Vec<bool>,
    link: [Vec<String>; 2],
    world: [[Vec<f64>; 3]; 2],
    in_link: [[Vec<f64>; 3]; 2],
}

impl Rows {
    fn into_table(self, scene: &Scene) -> Table {
        let names = schema(scene);
        let mut data: Vec<ColumnData> = vec![
            ColumnData::I64(self.motion),
            ColumnData::I32(self.step),
            ColumnData::F64(self.t),
        ];
        data.extend(self.joints.into_iter().map(ColumnData::F64));
        data.push(ColumnData::I32(self.flag));
        data.push(ColumnData::F64(self.clearance));
        data.push(ColumnData::F64(self.signed));
        data.push(ColumnData::Bool(self.env));
        let [l0, l1] = self.link;
        let [w0, w1] = self.world;
        let [k0, k1] = self.in_link;
        for (link, world, in_link) in [(l0, w0, k0), (l1, w1, k1)] {
            data.push(ColumnData::Str(link));
            data.extend(world.into_iter().map(ColumnData::F64));
            data.extend(in_link.into_iter().map(ColumnData::F64));
        }
        Table {
            columns: names
                .into_iter()
                .zip(data)
                .map(|((name, _), data)| Column { name, data })
                .collect(),
        }
    }
}

/// Generates chunks of a dataset on one scene (two arms).
#[derive(Debug)]
pub struct Generator<'s> {
    scene: &'s Scene,
    spec: DatasetSpec,
    iks: Vec<IkSolver<'s>>,
    /// The scene's touch frame.
    region: TaskRegion,
}

impl<'s> Generator<'s> {
    /// A generator for a two-arm scene.
    ///
    /// # Errors
    /// [`DatasetError::Setting`] when the scene is not a two-arm scene (it has no touch
    /// frame to draw conflicting targets from).
    pub fn new(scene: &'s Scene, spec: DatasetSpec) -> Result<Self, DatasetError> {
        let region = scene.task_region().map_err(|e| DatasetError::Setting {
            field: "scene",
            value: scene.name.clone(),
            message: e.to_string(),
        })?;
        let iks = scene
            .arms
            .iter()
            .map(|a| IkSolver::new(&a.robot, a.end_link))
            .collect();
        Ok(Self {
            scene,
            spec,
            iks,
            region,
        })
    }

    /// The settings.
    pub fn spec(&self) -> &DatasetSpec {
        &self.spec
    }

    fn random_free(&self, ctx: &mut QueryContext, rng: &mut ChaCha8Rng) -> [Vec<f64>; 2] {
        let arms = &self.scene.arms;
        let mut last = [Vec::new(), Vec::new()];
        for _ in 0..200 {
            let q1 = arms[OTHER].robot.random_configuration(rng);
            let q2 = arms[ADAPTIVE].robot.random_configuration(rng);
            if !ctx.in_collision_with(&[&q1, &q2], PairMask::ALL) {
                return [q1, q2];
            }
            last = [q1, q2];
        }
        last
    }

    /// A joint target for `arm` near the world point `p`, from `start`; `None` when IK fails
    /// or the result touches the table or the arm itself.
    fn ik_target(&self, arm: usize, p: Point3<f64>, start: &[f64], seed: u64) -> Option<Vec<f64>> {
        let a = &self.scene.arms[arm];
        let local = a.world_from_base.inverse_transform_point(&p);
        let settings = IkSettings {
            max_attempts: 6,
            max_solutions: 1,
            seed,
            ..IkSettings::default()
        };
        let target = IkTarget {
            position: Vector3::new(local.x, local.y, local.z),
            orientation: None,
        };
        self.iks[arm]
            .solve(&target, start, &settings)
            .ok()
            .map(|s| s.q)
    }

    /// Generates chunk `k` (exactly `spec.chunk_len(k)` rows).
    pub fn chunk(&self, k: u64) -> Table {
        let scene = self.scene;
        let spec = &self.spec;
        let rows_wanted = spec.chunk_len(k) as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        rng.set_stream(k);
        let mut ctx = QueryContext::new(scene);
        let n_joint_cols: usize = scene.arms.iter().map(|a| a.robot.dof()).sum();
        let mut rows = Rows {
            joints: vec![Vec::with_capacity(rows_wanted); n_joint_cols],
            ..Rows::default()
        };
        let (fx, fy, fz) = self.region.ranges();
        let mut local_motion: i64 = 0;
        let mut count = 0usize;
        while count < rows_wanted {
            let [s1, s2] = self.random_free(&mut ctx, &mut rng);
            let mut targets = [None, None];
            if rng.random::<f64>() < spec.conflict_probability {
                let p = Point3::new(
                    rng.random_range(fx[0]..=fx[1]),
                    rng.random_range(fy[0]..=fy[1]),
                    rng.random_range(fz[0]..=fz[1]),
                );
                for (arm, start) in [(OTHER, &s1), (ADAPTIVE, &s2)] {
                    let r = spec.conflict_spread_m * 0.5;
                    let offset = Vector3::new(
                        rng.random_range(-r..=r),
                        rng.random_range(-r..=r),
                        rng.random_range(-r..=r),
                    );
                    let seed = rng.random::<u64>();
                    targets[arm] = self.ik_target(arm, p + offset, start, seed);
                }
            }
            let [t1, t2] = targets;
            let t1 = t1.unwrap_or_else(|| scene.arms[OTHER].robot.random_configuration(&mut rng));
            let t2 =
                t2.unwrap_or_else(|| scene.arms[ADAPTIVE].robot.random_configuration(&mut rng));
            let dur = |a: &[f64], b: &[f64]| {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (y - x).abs())
                    .fold(0.0, f64::max)
                    / spec.joint_speed_rad_s
            };
            let (d1, d2) = (dur(&s1, &t1), dur(&s2, &t2));
            let total = d1.max(d2);
            // Saturating: an extreme ratio (a tiny period, huge joint limits) must not wrap to 0
            // steps, which would add no row and loop forever.
            let steps = ((total / spec.sample_period_s).ceil() as usize).saturating_add(1);
            let motion_id = ((k as i64) << 24) | local_motion;
            local_motion += 1;
            let mut q1 = s1.clone();
            let mut q2 = s2.clone();
            for step in 0..steps {
                if count >= rows_wanted {
                    break;
                }
                let t = (step as f64 * spec.sample_period_s).min(total);
                let f1 = if d1 > 0.0 { (t / d1).min(1.0) } else { 1.0 };
                let f2 = if d2 > 0.0 { (t / d2).min(1.0) } else { 1.0 };
                for i in 0..q1.len() {
                    q1[i] = s1[i] + f1 * (t1[i] - s1[i]);
                }
                for i in 0..q2.len() {
                    q2[i] = s2[i] + f2 * (t2[i] - s2[i]);
                }
                ctx.set_configuration(&[&q1, &q2]);
                let c = ctx.clearance_current(PairMask::ARM_ARM);
                let env = ctx.in_collision_current(PairMask::ENVIRONMENT);
                rows.motion.push(motion_id);
                rows.step.push(step as i32);
                rows.t.push(t);
                for (col, v) in rows.joints.iter_mut().zip(q1.iter().chain(q2.iter())) {
                    col.push(*v);
                }
                rows.flag.push(if c.in_collision { 0 } else { 1 });
                rows.clearance.push(c.distance_m);
                rows.env.push(env);
                match &c.closest {
                    Some(p) => {
                        rows.signed.push(p.signed_distance_m);
                        // Arm bodies come arm by arm, so in an arm–arm pair `a` is on arm_1.
                        let sides = [
                            (&p.b, p.b_in_world, p.b_in_link),
                            (&p.a, p.a_in_world, p.a_in_link),
                        ];
                        for (s, (r, w, l)) in sides.into_iter().enumerate() {
                            rows.link[s].push(r.name.clone());
                            for i in 0..3 {
                                rows.world[s][i].push(w[i]);
                                rows.in_link[s][i].push(l[i]);
                            }
                        }
                    }
                    None => {
                        rows.signed.push(f64::INFINITY);
                        for s in 0..2 {
                            rows.link[s].push(String::new());
                            for i in 0..3 {
                                rows.world[s][i].push(f64::NAN);
                                rows.in_link[s][i].push(f64::NAN);
                            }
                        }
                    }
                }
                count += 1;
            }
        }
        rows.into_table(scene)
    }
}

/// Counts of a table: rows, colliding rows, motions, rows with environment contact.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Counts {
    /// Rows.
    pub rows: u64,
    /// Rows with `flag = 0`.
    pub colliding: u64,
    /// Distinct motions.
    pub motions: u64,
    /// Rows with `env_contact`.
    pub env_contact: u64,
}

impl Counts {
    /// Counts of `t`.
    pub fn of(t: &Table) -> Self {
        let colliding = t
            .i32s("flag")
            .map_or(0, |f| f.iter().filter(|&&v| v == 0).count()) as u64;
        let env_contact = t
            .bools("env_contact")
            .map_or(0, |f| f.iter().filter(|&&v| v).count()) as u64;
        let motions = t.i64s("motion").map_or(0, |m| {
            m.iter()
                .zip(m.iter().skip(1))
                .filter(|(a, b)| a != b)
                .count()
                + usize::from(!m.is_empty())
        }) as u64;
        Self {
            rows: t.rows() as u64,
            colliding,
            motions,
            env_contact,
        }
    }

    /// Adds another count.
    pub fn add(&mut self, o: &Counts) {
        self.rows += o.rows;
        self.colliding += o.colliding;
        self.motions += o.motions;
        self.env_contact += o.env_contact;
    }

    /// Share of colliding rows.
    pub fn collision_ratio(&self) -> f64 {
        if self.rows == 0 {
            0.0
        } else {
            self.colliding as f64 / self.rows as f64
        }
    }
}
