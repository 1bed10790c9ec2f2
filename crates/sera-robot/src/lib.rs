//! # sera-robot: the robot model
//!
//! The first step of sera's data flow: a robot description (URDF) becomes a [`RobotModel`]
//! — a tree of links and joints with limits and collision geometry — with forward
//! kinematics for every link ([`RobotModel::fk_into`], allocation-free) and inverse
//! kinematics for a tip link ([`IkSolver`]).
//!
//! ```
//! use sera_robot::{builtin, IkSettings, IkSolver, IkTarget};
//! let robot = builtin("manipulator_h")?;
//! assert_eq!(robot.dof(), 6);
//! let tip = robot.link_id("end_link")?;
//! let ik = IkSolver::new(&robot, tip);
//! let sol = ik.solve(&IkTarget::position(0.30, 0.10, 0.25), &[0.0; 6], &IkSettings::default())?;
//! assert!(sol.position_error_m < 1e-4);
//! # Ok::<(), sera_robot::RobotError>(())
//! ```

mod builtin;
mod error;
mod fk;
mod ik;
pub mod mesh;
mod model;
mod urdf;

pub use builtin::{builtin, load_robot, BUILTIN_ROBOTS, MANIPULATOR_H_URDF};
pub use error::{chain, Result, RobotError};
pub use ik::{IkSettings, IkSolution, IkSolver, IkTarget};
pub use model::{
    Collision, Geometry, Joint, JointId, JointKind, JointLimits, Link, LinkId, Mimic, RobotModel,
};
pub use nalgebra;
pub use urdf::{load_urdf_file, parse_urdf, LoadOptions};
