//! # sera-scene: the dual-arm scene and its exact geometric queries
//!
//! The second step of sera's data flow. A [`Scene`] places robots ([`sera_robot`]) at base
//! poses beside static boxes (the table), turns every link's collision geometry into a
//! `parry3d-f64` shape and fixes the list of pairs to check (an allowed-collision matrix:
//! adjacent links and base-on-table contacts are excluded). A [`QueryContext`] answers:
//!
//! * [`QueryContext::in_collision`] — the fast boolean, with early exit;
//! * [`QueryContext::clearance`] — minimum distance, the pair, and the closest points in
//!   world and in each link's own frame (the SERA paper's eq. 1);
//! * [`QueryContext::swept_check`] — a straight joint-space segment, with a guarantee
//!   that no collision is missed between the checked states.
//!
//! ```
//! use sera_scene::{QueryContext, Scene};
//! let scene = Scene::builtin("dual_manipulator_h")?;
//! let mut ctx = QueryContext::new(&scene);
//! // At q = 0 both forearms point at each other and overlap mid-table.
//! assert!(ctx.in_collision(&[0.0; 6], &[0.0; 6]));
//! // Each arm turned 1.2 rad about its base: clear of each other, of the table and itself.
//! let turned = [1.2, 0.0, 0.0, 0.0, 0.0, 0.0];
//! let c = ctx.clearance(&turned, &turned);
//! assert!(!c.in_collision && c.distance_m > 0.0);
//! println!("closest: {:?}", c.closest.map(|p| (p.a, p.b, p.a_in_link)));
//! # Ok::<(), sera_scene::SceneError>(())
//! ```

pub mod acm;
mod body;
pub mod bound;
pub mod epa;
mod error;
mod export;
pub mod obb;
mod query;
mod scene;
mod swept;

pub use acm::{compute_acm, AcmFile, AcmReport, AcmSettings};
pub use body::{Body, MeshMode, Owner, Support};
pub use error::{Result, SceneError};
pub use export::{export_shapes, ShapeExport};
pub use query::{Clearance, ClosestPair, QueryContext};
pub use scene::{
    Arm, ArmEntry, BoxEntry, CollisionEntry, LinkRef, Pair, PairKind, PairMask, Role, Scene,
    SceneFile, StaticBox, TaskEntry, TaskRegion, ADAPTIVE, BUILTIN_SCENES, DUAL_MANIPULATOR_H_TOML,
    OTHER,
};
pub use swept::{SweptOutcome, SweptSettings};
