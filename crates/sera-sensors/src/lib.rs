//! # sera-sensors: proximity sensing on arm_2
//!
//! The third step of sera's data flow. arm_2 sees arm_1 only through ultrasonic range
//! sensors mounted on the faces of its links ([`site`]). The [`ultrasonic`] model answers
//! "how far is the nearest surface inside this sensor's cone?" on the exact geometry of a
//! [`sera_scene::Scene`]; a [`SensorArray`] adds the update period, noise and faults.

pub mod array;
pub mod placement;
pub mod site;
pub mod ultrasonic;

pub use array::{Faults, NoiseBurst, Reading, SensorArray, Status};
pub use placement::{CollisionEvent, LinkContact, PlacementSettings};
pub use site::{face_centre_sites, link_faces, Face, SensorSite, SiteRecord};
pub use ultrasonic::{Echo, TargetFilter, UltrasonicModel};
