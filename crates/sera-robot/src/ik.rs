//! Inverse kinematics: joint values that put a tip link at a target position (and, if
//! asked, orientation), within the joint limits.
//!
//! Method: damped least squares (Levenberg–Marquardt with adaptive damping) on the
//! geometric Jacobian, projected onto the joint limits after every step. The first attempt
//! starts from the caller's `start` configuration; further attempts start from seeded
//! uniform draws inside the limits. Up to [`IkSettings::max_solutions`] converged solutions
//! are collected and the one nearest to `start` (Euclidean, joint space) is returned, so the
//! answer is deterministic for a given seed. When no attempt converges the result is
//! [`RobotError::Unreachable`] with the best error found — never a clamped "almost".

use nalgebra::{DMatrix, DVector, Isometry3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, RobotError};
use crate::model::{JointId, JointKind, LinkId, RobotModel};

/// What the tip link's frame origin (and optionally orientation) should reach, in the
/// robot's root frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkTarget {
    /// Target position of the tip link's frame origin (m).
    pub position: Vector3<f64>,
    /// Optional target orientation of the tip link (`root_from_tip` rotation).
    pub orientation: Option<UnitQuaternion<f64>>,
}

impl IkTarget {
    /// A position-only target.
    pub fn position(x: f64, y: f64, z: f64) -> Self {
        Self {
            position: Vector3::new(x, y, z),
            orientation: None,
        }
    }
}

/// Solver settings; `Default` gives the values sera uses.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSettings {
    /// Iterations per attempt (default 100).
    pub max_iterations: usize,
    /// Attempts in all, the first from `start` (default 40).
    pub max_attempts: usize,
    /// Converged solutions to collect before choosing the nearest to `start` (default 3).
    pub max_solutions: usize,
    /// Position tolerance (default 1e-6 m).
    pub position_tolerance_m: f64,
    /// Orientation tolerance (default 1e-6 rad).
    pub orientation_tolerance_rad: f64,
    /// How many metres one radian of orientation error weighs in the step (default 0.2).
    pub orientation_weight_m_per_rad: f64,
    /// Largest joint change per iteration (default 0.4 rad or m).
    pub max_step: f64,
    /// Seed of the restart draws (default 0).
    pub seed: u64,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            max_attempts: 40,
            max_solutions: 3,
            position_tolerance_m: 1e-6,
            orientation_tolerance_rad: 1e-6,
            orientation_weight_m_per_rad: 0.2,
            max_step: 0.4,
            seed: 0,
        }
    }
}

/// A converged IK solution.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// Joint values in DoF order (joints outside the tip chain keep their `start` values).
    pub q: Vec<f64>,
    /// Remaining position error (m).
    pub position_error_m: f64,
    /// Remaining orientation error (rad; 0 for position-only targets).
    pub orientation_error_rad: f64,
    /// Attempts made in all.
    pub attempts: usize,
}

/// An IK solver for one tip link of one robot.
#[derive(Debug, Clone)]
pub struct IkSolver<'a> {
    robot: &'a RobotModel,
    tip: LinkId,
    /// DoF indices that move the tip.
    dofs: Vec<usize>,
    /// Joints of the chain (root side first).
    chain: Vec<JointId>,
}

impl<'a> IkSolver<'a> {
    /// A solver for `tip`.
    pub fn new(robot: &'a RobotModel, tip: LinkId) -> Self {
        let chain = robot.chain_to(tip);
        let mut dofs: Vec<usize> = chain
            .iter()
            .filter_map(|j| {
                let joint = &robot.joints[j.0];
                joint
                    .dof_index
                    .or_else(|| joint.mimic.and_then(|m| robot.joints[m.master.0].dof_index))
            })
            .collect();
        dofs.sort_unstable();
        dofs.dedup();
        Self {
            robot,
            tip,
            dofs,
            chain,
        }
    }

    /// The tip link.
    pub fn tip(&self) -> LinkId {
        self.tip
    }

    /// Solves for `target`, preferring the solution nearest to `start` (DoF order).
    ///
    /// # Errors
    /// `start` errors of [`RobotModel::check_joints`] (length, NaN; a start outside the
    /// limits is an error too), [`RobotError::NonFiniteTarget`], or
    /// [`RobotError::Unreachable`] when no attempt converges.
    pub fn solve(
        &self,
        target: &IkTarget,
        start: &[f64],
        settings: &IkSettings,
    ) -> Result<IkSolution> {
        self.robot.check_joints(start)?;
        if target.position.iter().any(|v| !v.is_finite()) {
            return Err(RobotError::NonFiniteTarget {
                what: "position",
                value: format!("{:?}", target.position.as_slice()),
            });
        }
        if let Some(o) = target.orientation {
            if o.coords.iter().any(|v| !v.is_finite()) {
                return Err(RobotError::NonFiniteTarget {
                    what: "orientation",
                    value: format!("{:?}", o.coords.as_slice()),
                });
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
        let mut poses = vec![Isometry3::identity(); self.robot.links.len()];
        let mut best: Option<(f64, f64)> = None;
        let mut solutions: Vec<(Vec<f64>, f64, f64)> = Vec::new();
        let mut attempts = 0;
        for attempt in 0..settings.max_attempts {
            attempts = attempt + 1;
            let mut q = start.to_vec();
            if attempt > 0 {
                for &d in &self.dofs {
                    let lim = self.robot.joints[self.robot.dof_joints[d].0].limits;
                    let (lo, hi) = lim.sampling_range();
                    q[d] = rng.random_range(lo..=hi);
                }
            }
            let (pe, oe) = self.descend(target, &mut q, settings, &mut poses);
            let score = pe + oe * settings.orientation_weight_m_per_rad;
            if best.is_none_or(|(bp, bo)| score < bp + bo * settings.orientation_weight_m_per_rad) {
                best = Some((pe, oe));
            }
            if pe <= settings.position_tolerance_m && oe <= settings.orientation_tolerance_rad {
                solutions.push((q, pe, oe));
                if solutions.len() >= settings.max_solutions {
                    break;
                }
            }
        }
        let dist = |q: &[f64]| -> f64 { q.iter().zip(start).map(|(a, b)| (a - b) * (a - b)).sum() };
        solutions
            .into_iter()
            .min_by(|a, b| dist(&a.0).total_cmp(&dist(&b.0)))
            .map(|(q, pe, oe)| IkSolution {
                q,
                position_error_m: pe,
                orientation_error_rad: oe,
                attempts,
            })
            .ok_or_else(|| {
                let (pe, oe) = best.unwrap_or((f64::INFINITY, f64::INFINITY));
                RobotError::Unreachable {
                    robot: self.robot.name.clone(),
                    tip: self.robot.links[self.tip.0].name.clone(),
                    target: [target.position.x, target.position.y, target.position.z],
                    best_position_error_m: pe,
                    best_orientation_error_rad: oe,
                    attempts,
                }
            })
    }

    /// Errors (position m, orientation rad) and the stacked weighted error vector.
    fn error(
        &self,
        target: &IkTarget,
        poses: &[Isometry3<f64>],
        w: f64,
    ) -> (f64, f64, DVector<f64>) {
        let tip = &poses[self.tip.0];
        let dp = target.position - tip.translation.vector;
        match target.orientation {
            None => (dp.norm(), 0.0, DVector::from_column_slice(dp.as_slice())),
            Some(o) => {
                let dr = (o * tip.rotation.inverse()).scaled_axis();
                let mut e = DVector::zeros(6);
                e.fixed_rows_mut::<3>(0).copy_from(&dp);
                e.fixed_rows_mut::<3>(3).copy_from(&(dr * w));
                (dp.norm(), dr.norm(), e)
            }
        }
    }

    /// Damped least squares from `q` (in place). Returns the final errors.
    fn descend(
        &self,
        target: &IkTarget,
        q: &mut [f64],
        s: &IkSettings,
        poses: &mut [Isometry3<f64>],
    ) -> (f64, f64) {
        let robot = self.robot;
        let w = s.orientation_weight_m_per_rad;
        let rows = if target.orientation.is_some() { 6 } else { 3 };
        let n = self.dofs.len();
        robot.fk_into(q, poses);
        let (mut pe, mut oe, mut e) = self.error(target, poses, w);
        let mut lambda = 1e-2;
        let mut trial = q.to_vec();
        for _ in 0..s.max_iterations {
            if pe <= s.position_tolerance_m && oe <= s.orientation_tolerance_rad {
                break;
            }
            let tip_p = poses[self.tip.0].translation.vector;
            let mut jac = DMatrix::<f64>::zeros(rows, n);
            for &jid in &self.chain {
                let joint = &robot.joints[jid.0];
                let (dof, k) = match (joint.dof_index, joint.mimic) {
                    (Some(d), _) => (d, 1.0),
                    (None, Some(m)) => match robot.joints[m.master.0].dof_index {
                        Some(d) => (d, m.multiplier),
                        None => continue,
                    },
                    _ => continue,
                };
                let Some(col) = self.dofs.iter().position(|&d| d == dof) else {
                    continue;
                };
                let frame = &poses[joint.child.0];
                let axis = frame.rotation * joint.axis.into_inner();
                let (lin, ang) = match joint.kind {
                    JointKind::Revolute | JointKind::Continuous => {
                        (axis.cross(&(tip_p - frame.translation.vector)), axis)
                    }
                    JointKind::Prismatic => (axis, Vector3::zeros()),
                    JointKind::Fixed => continue,
                };
                for r in 0..3 {
                    jac[(r, col)] += k * lin[r];
                    if rows == 6 {
                        jac[(3 + r, col)] += k * ang[r] * w;
                    }
                }
            }
            let jjt = &jac * jac.transpose();
            let mut improved = false;
            for _ in 0..8 {
                let mut a = jjt.clone();
                for r in 0..rows {
                    a[(r, r)] += lambda * lambda;
                }
                let Some(chol) = a.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let mut dq = jac.transpose() * chol.solve(&e);
                let m = dq.amax();
                if m > s.max_step {
                    dq *= s.max_step / m;
                }
                trial.copy_from_slice(q);
                for (c, &d) in self.dofs.iter().enumerate() {
                    let lim = robot.joints[robot.dof_joints[d].0].limits;
                    trial[d] = (trial[d] + dq[c]).clamp(lim.lower, lim.upper);
                }
                robot.fk_into(&trial, poses);
                let (tpe, toe, te) = self.error(target, poses, w);
                if te.norm() < e.norm() {
                    q.copy_from_slice(&trial);
                    (pe, oe, e) = (tpe, toe, te);
                    lambda = (lambda * 0.3).max(1e-6);
                    improved = true;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                robot.fk_into(q, poses);
                break;
            }
        }
        (pe, oe)
    }
}
