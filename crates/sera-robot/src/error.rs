//! The one error type of `sera-robot`.
//!
//! Every variant names what the user has to fix: the file, the element, the joint, the value
//! and the limit. A failed IK is an [`RobotError::Unreachable`] value, never a clamped answer.

use std::path::PathBuf;

/// Errors from loading a robot description or from kinematic queries on user input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// A file could not be read. Check the path and permissions.
    #[error("cannot read {path}")]
    Io {
        /// The file that could not be read.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The URDF is not well-formed XML (truncated, unbalanced tags, bad attribute syntax).
    #[error("{file}:{line}:{column}: malformed URDF XML: {message}")]
    UrdfXml {
        /// The URDF file (or `<string>` for in-memory text).
        file: String,
        /// 1-based line of the problem.
        line: u32,
        /// 1-based column of the problem.
        column: u32,
        /// What the XML parser found.
        message: String,
    },
    /// The URDF is well-formed XML but breaks the URDF format: an element or attribute is
    /// missing or has an invalid value.
    #[error("{file}:{line}: invalid URDF element {element}: {message}")]
    UrdfInvalid {
        /// The URDF file (or `<string>`).
        file: String,
        /// 1-based line of the element (0 when unknown).
        line: u32,
        /// The element, e.g. `<joint name="joint3">`.
        element: String,
        /// What is wrong with it.
        message: String,
    },
    /// A `<mesh filename=…>` could not be found on disk.
    #[error("{file}: link '{link}': mesh '{mesh}' not found (tried: {tried})")]
    MeshNotFound {
        /// The URDF that references the mesh.
        file: String,
        /// The link whose geometry uses it.
        link: String,
        /// The filename as written in the URDF.
        mesh: String,
        /// Every path that was tried, separated by ", ".
        tried: String,
    },
    /// A mesh file exists but could not be parsed (or has a format sera does not read).
    #[error("mesh {path}: {message}")]
    MeshParse {
        /// The mesh file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// `builtin:NAME` names no model shipped with sera.
    #[error("unknown builtin robot '{name}' (available: {available})")]
    UnknownBuiltin {
        /// The name that was asked for.
        name: String,
        /// The builtin names, separated by ", ".
        available: String,
    },
    /// A link name that the robot does not have.
    #[error("robot '{robot}' has no link '{link}'")]
    UnknownLink {
        /// The robot's name.
        robot: String,
        /// The requested link.
        link: String,
    },
    /// The joint vector has the wrong length.
    #[error("robot '{robot}' expects {expected} joint values ({names}), got {got}")]
    JointCount {
        /// The robot's name.
        robot: String,
        /// How many values are needed.
        expected: usize,
        /// How many were given.
        got: usize,
        /// The joint names in order, separated by ", ".
        names: String,
    },
    /// A joint value is NaN or infinite.
    #[error("joint '{joint}' value {value} is not a finite number")]
    NonFinite {
        /// The joint.
        joint: String,
        /// The offending value.
        value: f64,
    },
    /// A joint value is outside the joint's position limits.
    #[error("joint '{joint}' value {value} is outside its limits [{lower}, {upper}]")]
    OutOfLimits {
        /// The joint.
        joint: String,
        /// The offending value.
        value: f64,
        /// Lower position limit.
        lower: f64,
        /// Upper position limit.
        upper: f64,
    },
    /// A target position or orientation contains NaN or infinity.
    #[error("IK target {what} is not finite: {value}")]
    NonFiniteTarget {
        /// Which part of the target (`position` or `orientation`).
        what: &'static str,
        /// The value as text.
        value: String,
    },
    /// No joint configuration within the limits reaches the IK target.
    #[error(
        "target {target:?} is unreachable for '{robot}' tip '{tip}' within the joint limits \
         (best position error {best_position_error_m:.4} m, orientation error \
         {best_orientation_error_rad:.4} rad after {attempts} attempts)"
    )]
    Unreachable {
        /// The robot's name.
        robot: String,
        /// The IK tip link.
        tip: String,
        /// The requested position, world (root-link) frame.
        target: [f64; 3],
        /// The smallest position error any attempt reached.
        best_position_error_m: f64,
        /// The orientation error of that attempt (0 when no orientation was asked for).
        best_orientation_error_rad: f64,
        /// How many seeded attempts were made.
        attempts: usize,
    },
}

/// `Result` with [`RobotError`].
pub type Result<T> = std::result::Result<T, RobotError>;

/// Every cause of `e`, joined as "outer: inner: …" — how the command line, the pipeline and
/// the Python exceptions print an error (one place, in the lowest crate).
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}
