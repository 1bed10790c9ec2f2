//! Forward kinematics: the world (root-link) pose of every link.
//!
//! [`RobotModel::fk_into`] is the hot path: a fixed joint order (DoF order), an output slice
//! the caller owns, no allocation and no checks beyond `debug_assert!`. [`RobotModel::fk`] is
//! the checked form for user input.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};

use crate::error::Result;
use crate::model::{Joint, JointKind, RobotModel};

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
        for &jid in &self.topo_joints {
            let joint = &self.joints[jid.0];
            let parent = out[joint.parent.0];
            out[joint.child.0] = parent * self.joint_transform(joint, q);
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
