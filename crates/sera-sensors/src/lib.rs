//! # sera-sensors: proximity sensing on arm_2
//!
//! The third step of sera's data flow. arm_2 sees arm_1 only through ultrasonic range
//! sensors mounted on the faces of its links ([`site`]). A [`RangeSensor`] answers "how far
//! is the nearest surface inside this sensor's field?" on the exact geometry of a
//! [`sera_scene::Scene`] — the [`ultrasonic`] model (the paper's) or the [`tof`] one; a
//! [`SensorArray`] adds the update period, noise and faults.

pub mod array;
pub mod error;
pub mod file;
pub mod multizone;
pub mod place;
pub mod placement;
pub mod sensor;
pub mod site;
pub mod tof;
pub mod ultrasonic;

pub use array::{Faults, NoiseBurst, Reading, SensorArray, Status};
pub use error::SensorError;
pub use file::{MethodReport, SensorsFile};
pub use place::{place, Placement};
pub use placement::{CollisionEvent, LinkContact, PlacementSettings};
pub use sensor::{Echo, RangeSensor, Sensor, TargetFilter};
pub use site::{face_centre_sites, link_faces, Face, SensorSite, SiteRecord};
pub use tof::TofModel;
pub use ultrasonic::UltrasonicModel;
