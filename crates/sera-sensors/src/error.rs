//! The one error type of `sera-sensors`: a sensors file that cannot be read, a sensor site
//! that does not fit the scene — each naming the file, the sensor and the value.

use std::path::PathBuf;

/// Errors reading sensor sites and sensors files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SensorError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A sensors file that is not the JSON `sera place-sensors` writes.
    #[error("{path}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// What the parser found (with line and column).
        #[source]
        source: serde_json::Error,
    },
    /// A sensor on an arm the scene does not have.
    #[error("sensor '{sensor}': unknown arm '{arm}' (the scene's arms: {arms})")]
    UnknownArm {
        /// The sensor's name.
        sensor: String,
        /// The arm it names.
        arm: String,
        /// The scene's arms, comma-separated.
        arms: String,
    },
    /// A sensor on a link its arm does not have.
    #[error("sensor '{sensor}': {source}")]
    UnknownLink {
        /// The sensor's name.
        sensor: String,
        /// The robot model's answer (naming the link and the links there are).
        #[source]
        source: Box<sera_robot::RobotError>,
    },
    /// A pose that is not finite or whose quaternion is not (near) unit.
    #[error("sensor '{sensor}': pose is not finite / quaternion is not unit (xyz {xyz:?}, xyzw {xyzw:?})")]
    BadPose {
        /// The sensor's name.
        sensor: String,
        /// Its position.
        xyz: [f64; 3],
        /// Its quaternion.
        xyzw: [f64; 4],
    },
    /// A sensors file with no sensor in it.
    #[error("{path}: field 'sensors' holds no sensor")]
    NoSensors {
        /// The file.
        path: PathBuf,
    },
    /// A placement or sensor setting out of its range.
    #[error("setting '{field}' = {value}: must be {allowed}")]
    Setting {
        /// The field (the command's flag of the same name).
        field: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: &'static str,
    },
}
