//! Robot models shipped inside sera, so nothing outside the repository is needed.

use crate::error::{Result, RobotError};
use crate::model::RobotModel;
use crate::urdf::{parse_urdf, LoadOptions};

/// The URDF text of the built-in ROBOTIS Manipulator-H model (cuboid collision links).
pub const MANIPULATOR_H_URDF: &str =
    include_str!("../../../assets/robots/manipulator_h/manipulator_h.urdf");

/// Names accepted by [`builtin`].
pub const BUILTIN_ROBOTS: &[&str] = &["manipulator_h"];

/// Loads a built-in robot by name (without the `builtin:` prefix).
///
/// # Errors
/// [`RobotError::UnknownBuiltin`] for a name not in [`BUILTIN_ROBOTS`].
pub fn builtin(name: &str) -> Result<RobotModel> {
    match name {
        "manipulator_h" => parse_urdf(
            MANIPULATOR_H_URDF,
            "builtin:manipulator_h",
            None,
            &LoadOptions::default(),
        ),
        other => Err(RobotError::UnknownBuiltin {
            name: other.to_owned(),
            available: BUILTIN_ROBOTS.join(", "),
        }),
    }
}

/// Loads `builtin:NAME` or a URDF path.
///
/// # Errors
/// Those of [`builtin`] and [`crate::load_urdf_file`].
pub fn load_robot(spec: &str, options: &LoadOptions) -> Result<RobotModel> {
    match spec.strip_prefix("builtin:") {
        Some(name) => builtin(name),
        None => crate::urdf::load_urdf_file(std::path::Path::new(spec), options),
    }
}
