//! Forward kinematics: the world (root-link) pose of every link.
//!
//! [`RobotModel::fk_into`] is the hot path: a fixed joint order (DoF order), an output slice
//! the caller owns, no allocation and no checks beyond `debug_assert!`. [`RobotModel::fk`] is
//! the checked form for user input.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

use crate::error::Result;
use crate::model::{FkStep, Joint, JointId, JointKind, Motion, RobotModel, Source};

/// Builds the FK plan from joints in topological order.
pub(crate) fn plan(model: &RobotModel, topo: &[JointId]) -> Vec<FkStep> {
    topo.iter()
        .map(|jid| {
            let j = &model.joints[jid.0];
            let source = match (j.dof_index, j.mimic) {
                (Some(i), _) => Some(Source::Dof(i)),
                (None, Some(m)) => model.joints[m.master.0]
                    .dof_index
                    .map(|i| Source::Mimic(i, m.multiplier, m.offset)),
                _ => None,
            };
            let axis = j.axis.into_inner();
            let motion = match (j.kind, source) {
                (JointKind::Revolute | JointKind::Continuous, Some(source)) => {
                    Motion::Rotate { axis, source }
                }
                (JointKind::Prismatic, Some(source)) => Motion::Slide { axis, source },
                _ => Motion::Fixed,
            };
            let rot = j.parent_from_joint.rotation;
            FkStep {
                parent: j.parent.0,
                child: j.child.0,
                origin_translation: j.parent_from_joint.translation.vector,
                origin_rotation: (rot.angle() != 0.0).then_some(rot),
                motion,
            }
        })
        .collect()
}

impl RobotModel {
    /// Computes `root_from_link` for every link into `out` (indexed by `LinkId`).
    ///
    /// `q` is in DoF order and is not checked: call [`RobotModel::check_joints`] first when it
    /// comes from a user.
    ///
    /// # Panics
    /// When `out.len() != self.links.len()` or `q.len() != self.dof()` (programming errors).
    ///
    /// # Example
    /// ```
    /// let robot = sera_robot::builtin("manipulator_h").unwrap();
    /// let mut poses = vec![nalgebra::Isometry3::identity(); robot.links.len()];
    /// robot.fk_into(&[0.0; 6], &mut poses);
    /// let end = robot.link_id("end_link").unwrap();
    /// assert!((poses[end.0].translation.vector - nalgebra::Vector3::new(0.411, 0.0, 0.453)).norm() < 1e-12);
    /// ```
    #[inline]
    pub fn fk_into(&self, q: &[f64], out: &mut [Isometry3<f64>]) {
        self.fk_into_with_base(&Isometry3::identity(), q, out);
    }

    /// As [`RobotModel::fk_into`], but every pose is `world_from_link` for a robot whose
    /// root link sits at `world_from_root` (saves one multiplication per link over
    /// transforming afterwards).
    #[inline]
    pub fn fk_into_with_base(
        &self,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        out: &mut [Isometry3<f64>],
    ) {
        assert_eq!(out.len(), self.links.len(), "fk_into: output length");
        assert_eq!(q.len(), self.dof(), "fk_into: joint vector length");
        out[self.root.0] = *world_from_root;
        for step in &self.fk_plan {
            let parent = out[step.parent];
            // parent * origin, without a quaternion product when the origin has no rotation.
            let (t, r) = match step.origin_rotation {
                None => (
                    parent.translation.vector + parent.rotation * step.origin_translation,
                    parent.rotation,
                ),
                Some(rot) => (
                    parent.translation.vector + parent.rotation * step.origin_translation,
                    parent.rotation * rot,
                ),
            };
            out[step.child] = match step.motion {
                Motion::Fixed => Isometry3::from_parts(t.into(), r),
                Motion::Rotate { axis, source } => {
                    let (s, c) = (0.5 * source.value(q)).sin_cos();
                    let about = UnitQuaternion::new_unchecked(Quaternion::new(
                        c,
                        axis.x * s,
                        axis.y * s,
                        axis.z * s,
                    ));
                    Isometry3::from_parts(t.into(), r * about)
                }
                Motion::Slide { axis, source } => {
                    Isometry3::from_parts((t + r * (axis * source.value(q))).into(), r)
                }
            };
        }
    }

    /// `parent_from_child` of one joint at the given DoF vector.
    #[inline]
    pub fn joint_transform(&self, joint: &Joint, q: &[f64]) -> Isometry3<f64> {
        match joint.kind {
            JointKind::Fixed => joint.parent_from_joint,
            JointKind::Revolute | JointKind::Continuous => {
                let angle = self.joint_value(joint, q);
                joint.parent_from_joint * UnitQuaternion::from_axis_angle(&joint.axis, angle)
            }
            JointKind::Prismatic => {
                let d = self.joint_value(joint, q);
                joint.parent_from_joint * Translation3::from(joint.axis.into_inner() * d)
            }
        }
    }

    /// Checked FK: validates `q` (length, finite, limits) and returns every link's pose.
    ///
    /// # Errors
    /// The errors of [`RobotModel::check_joints`].
    pub fn fk(&self, q: &[f64]) -> Result<Vec<Isometry3<f64>>> {
        self.check_joints(q)?;
        let mut out = vec![Isometry3::identity(); self.links.len()];
        self.fk_into(q, &mut out);
        Ok(out)
    }
}
