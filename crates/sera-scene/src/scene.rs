//! The scene: arms at base poses, static boxes, collision bodies and the pair list.
//!
//! The pair list is decided once, when the scene is built, like an SRDF's
//! allowed-collision matrix: every arm–arm link pair, every arm link against every static
//! box except the arm's base links (which stand on the table), and every pair of links of
//! one arm except adjacent links, links of the rigid base group and the pairs the scene
//! allows explicitly. Queries then only walk that list.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::shape::SharedShape;
use sera_robot::{load_robot, LinkId, LoadOptions, RobotModel};
use serde::{Deserialize, Serialize};

use crate::body::{Body, MeshMode, Owner};
use crate::error::{Result, SceneError};

/// Names accepted by [`Scene::builtin`].
pub const BUILTIN_SCENES: &[&str] = &["dual_manipulator_h"];

/// The TOML text of the built-in default scene (SPEC.md), also shipped as
/// `assets/scenes/dual_manipulator_h.toml`.
pub const DUAL_MANIPULATOR_H_TOML: &str =
    include_str!("../../../assets/scenes/dual_manipulator_h.toml");

/// An arm placed in the world.
#[derive(Debug, Clone)]
pub struct Arm {
    /// Arm name (`arm_1`, `arm_2`, ...).
    pub name: String,
    /// The robot (shared between arms of the same model).
    pub robot: Arc<RobotModel>,
    /// Pose of the robot's root link in the world.
    pub world_from_base: Isometry3<f64>,
    /// End-effector link (IK tip).
    pub end_link: LinkId,
    /// Per link, per DoF: the displacement bound of [`RobotModel::displacement_bounds`]
    /// for this link's collision bodies.
    pub displacement_bounds: Vec<Vec<f64>>,
    /// Per DoF: the joints it drives (bit `j` for joint `j`; its own and the joints that
    /// mimic it), as [`crate::Body::joint_mask`] counts them.
    pub dof_joint_masks: Vec<u64>,
    /// The scene file's `start` configuration, checked against the robot.
    pub start: Option<Vec<f64>>,
}

/// A static box (e.g. the table).
#[derive(Debug, Clone)]
pub struct StaticBox {
    /// Name used in reports and allowed-collision lists.
    pub name: String,
    /// Full side lengths (m).
    pub size: Vector3<f64>,
    /// Pose of the box centre.
    pub world_from_box: Isometry3<f64>,
}

/// What kind of pair a collision pair is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairKind {
    /// Links of two different arms.
    ArmArm,
    /// An arm link and a static box.
    ArmStatic,
    /// Two links of the same arm.
    SelfCollision,
}

/// Which pair kinds a query considers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PairMask {
    /// Arm–arm pairs.
    pub arm_arm: bool,
    /// Arm–static pairs.
    pub arm_static: bool,
    /// Self-collision pairs.
    pub self_collision: bool,
}

impl PairMask {
    /// Every pair.
    pub const ALL: Self = Self {
        arm_arm: true,
        arm_static: true,
        self_collision: true,
    };
    /// Only arm–arm pairs (the paper's collision flag between the two arms).
    pub const ARM_ARM: Self = Self {
        arm_arm: true,
        arm_static: false,
        self_collision: false,
    };

    /// Everything but arm–arm pairs: contact with the table (statics) or with oneself.
    pub const ENVIRONMENT: Self = Self {
        arm_arm: false,
        arm_static: true,
        self_collision: true,
    };

    /// Whether `kind` is selected.
    #[inline]
    pub fn contains(&self, kind: PairKind) -> bool {
        match kind {
            PairKind::ArmArm => self.arm_arm,
            PairKind::ArmStatic => self.arm_static,
            PairKind::SelfCollision => self.self_collision,
        }
    }
}

/// A pair of bodies that queries check.
#[derive(Debug, Clone, Copy)]
pub struct Pair {
    /// First body index.
    pub a: usize,
    /// Second body index.
    pub b: usize,
    /// Its kind.
    pub kind: PairKind,
}

/// A named link or static box in reports: `arm_2/link4`, `table`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct LinkRef {
    /// Arm name, or `None` for a static box.
    pub arm: Option<String>,
    /// Link or box name.
    pub name: String,
}

impl std::fmt::Display for LinkRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.arm {
            Some(a) => write!(f, "{a}/{}", self.name),
            None => write!(f, "{}", self.name),
        }
    }
}

/// A scene file (TOML). Unknown keys are errors.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Scene name.
    pub name: String,
    /// Arms, in order (`q1` is the first).
    #[serde(rename = "arm")]
    pub arms: Vec<ArmEntry>,
    /// Static boxes.
    #[serde(rename = "box", default)]
    pub boxes: Vec<BoxEntry>,
    /// Collision settings.
    #[serde(default)]
    pub collision: CollisionEntry,
    /// The shared task: where targets and touches are drawn (two-arm scenes).
    #[serde(default)]
    pub task: Option<TaskEntry>,
}

/// What an arm does in a two-arm scene: `other` moves on its own (the paper's arm_1, which
/// sera never drives), `adaptive` is the arm sera drives around it (arm_2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Moves on its own, oblivious of the other arm.
    Other,
    /// Driven by sera: senses the other arm and keeps away from it.
    Adaptive,
}

/// Index in [`Scene::arms`] of the arm whose [`Role`] is `other` in a two-arm scene: the
/// loader orders the arms by role, so that code can name the role instead of counting.
pub const OTHER: usize = 0;
/// Index in [`Scene::arms`] of the arm whose [`Role`] is `adaptive` in a two-arm scene.
pub const ADAPTIVE: usize = 1;

/// The `[task]` table: the touch frame (SPEC.md) — a box of half sizes `region_half` (m)
/// around `region_centre` in x, y, between heights `region_z` above the table.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskEntry {
    /// Centre of the frame in x, y (m); default: midway between the two arms' bases.
    #[serde(default)]
    pub region_centre: Option<[f64; 2]>,
    /// Half sizes in x, y (m); default 0.20 × 0.30.
    #[serde(default = "TaskRegion::default_half")]
    pub region_half: [f64; 2],
    /// Heights (m); default 0.05–0.30.
    #[serde(default = "TaskRegion::default_z")]
    pub region_z: [f64; 2],
}

/// Where the task happens: the touch frame both dataset generation and scenarios draw
/// their target and touch points from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TaskRegion {
    /// Centre in x, y (m).
    pub centre: [f64; 2],
    /// Half sizes in x, y (m).
    pub half: [f64; 2],
    /// Lowest and highest height (m).
    pub z: [f64; 2],
}

impl TaskRegion {
    fn default_half() -> [f64; 2] {
        [0.20, 0.30]
    }
    fn default_z() -> [f64; 2] {
        [0.05, 0.30]
    }

    /// The x, y and z ranges.
    pub fn ranges(&self) -> ([f64; 2], [f64; 2], [f64; 2]) {
        let [cx, cy] = self.centre;
        let [hx, hy] = self.half;
        ([cx - hx, cx + hx], [cy - hy, cy + hy], self.z)
    }
}

/// One `[[arm]]` of a scene file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmEntry {
    /// Arm name.
    pub name: String,
    /// `builtin:NAME` or a URDF path (relative to the scene file).
    pub urdf: String,
    /// Base position (m).
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Base orientation, roll-pitch-yaw (rad), URDF convention.
    #[serde(default)]
    pub rpy: [f64; 3],
    /// End-effector link (default: the deepest link).
    #[serde(default)]
    pub end_link: Option<String>,
    /// What the arm does in a two-arm scene (default: the first `other`, the second
    /// `adaptive`; one given, the other arm takes the other role).
    #[serde(default)]
    pub role: Option<Role>,
    /// An SRDF whose `<disable_collisions>` pairs (this arm's links) are not checked
    /// (relative to the scene file).
    #[serde(default)]
    pub srdf: Option<PathBuf>,
    /// Where the arm starts each episode (DoF order; default: see
    /// [`Scene::start_configuration`]).
    #[serde(default)]
    pub start: Option<Vec<f64>>,
    /// Narrower position limits for some joints, `{ joint_name = [lower, upper] }` (rad or
    /// m), inside the URDF's own: e.g. a UR5's shoulder kept above the table, as a cell's
    /// `joint_limits.yaml` would.
    #[serde(default)]
    pub limits: std::collections::BTreeMap<String, [f64; 2]>,
}

/// One `[[box]]` of a scene file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxEntry {
    /// Box name.
    pub name: String,
    /// Full side lengths (m).
    pub size: [f64; 3],
    /// Centre position (m).
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Orientation, roll-pitch-yaw (rad).
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// The `[collision]` table of a scene file.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionEntry {
    /// Extra allowed pairs, `["arm_1/link2", "arm_1/link4"]` or with a box name.
    #[serde(default)]
    pub allowed: Vec<[String; 2]>,
    /// How meshes are represented.
    #[serde(default)]
    pub mesh_mode: MeshMode,
    /// Search path for `package://` meshes (relative to the scene file).
    #[serde(default)]
    pub package_paths: Vec<PathBuf>,
    /// An allowed-collision matrix written by `sera scene acm` (relative to the scene file):
    /// its pairs are not checked.
    #[serde(default)]
    pub acm: Option<PathBuf>,
}

/// A built scene, ready for queries (see [`crate::QueryContext`]).
#[derive(Debug, Clone)]
pub struct Scene {
    /// Scene name.
    pub name: String,
    /// The arms.
    pub arms: Vec<Arm>,
    /// Static boxes.
    pub statics: Vec<StaticBox>,
    /// All collision bodies (arm bodies first, arm by arm, then statics).
    pub bodies: Vec<Body>,
    /// Pairs that queries check.
    pub pairs: Vec<Pair>,
    /// Pairs excluded from checking, with the reason: `adjacent`, `base`, `allowed` (the
    /// scene's list), `srdf`, `default` / `always` / `never` (an ACM of [`crate::acm`]), `out_of_reach`.
    pub excluded: Vec<(LinkRef, LinkRef, &'static str)>,
    /// The `out_of_reach` pairs, with a lower bound of their distance in any configuration:
    /// they never touch, so collision checks skip them, but the nearest pair of a
    /// configuration where every checked pair is far apart may be one of them — clearance
    /// queries visit those whose bound is below the distance found, so the clearance is
    /// exact.
    pub far_pairs: Vec<(Pair, f64)>,
    /// The order in which [`crate::QueryContext::in_collision_with`] visits [`Self::pairs`]
    /// (indices): by decreasing collision rate per unit of test cost, as counted on a fixed
    /// sample of random configurations when the scene is built, so that a colliding
    /// configuration is usually found cheaply, at its first few pairs. Only the work changes, never an answer; a
    /// list that is not a permutation of the pairs (after editing them) is ignored.
    pub collision_order: Vec<u32>,
    /// The touch frame of a two-arm scene (arms ordered by role: [`OTHER`], [`ADAPTIVE`]).
    pub task: Option<TaskRegion>,
    /// How the scene's meshes are represented.
    pub mesh_mode: MeshMode,
}

/// Random configurations on which a scene counts how often each pair collides (for
/// [`Scene::collision_order`]): about 1.5 ms of a mesh scene's build (scenario generation
/// builds one-arm scenes per seed, so this stays small).
const COLLISION_ORDER_SAMPLES: usize = 256;

/// A pair not to check, why (as [`Scene::excluded`] names it), and where it was written
/// (for errors).
type Allowed = ([String; 2], &'static str, String);

fn isometry(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

impl Scene {
    /// The built-in scene `name` (without `builtin:`).
    ///
    /// # Errors
    /// [`SceneError::UnknownBuiltin`].
    pub fn builtin(name: &str) -> Result<Self> {
        match name {
            "dual_manipulator_h" => {
                Self::from_toml_str(DUAL_MANIPULATOR_H_TOML, "builtin:dual_manipulator_h", None)
            }
            other => Err(SceneError::UnknownBuiltin {
                name: other.to_owned(),
                available: BUILTIN_SCENES.join(", "),
            }),
        }
    }

    /// `builtin:NAME` or a TOML scene file path.
    ///
    /// # Errors
    /// Any [`SceneError`] from reading or building the scene.
    pub fn load(spec: &str) -> Result<Self> {
        Self::load_edited(spec, |_| {})
    }

    /// [`Scene::load`] without the scene file's `[collision] acm` (an ACM is computed from
    /// the scene as it is without one; its SRDFs and `allowed` pairs still apply).
    ///
    /// # Errors
    /// As [`Scene::load`].
    pub fn load_without_acm(spec: &str) -> Result<Self> {
        Self::load_edited(spec, |f| f.collision.acm = None)
    }

    /// The scene an ACM is computed on: [`Scene::load_without_acm`], and with
    /// [`MeshMode::Obb`] the meshes' convex hulls instead of their boxes — the boxes overlap
    /// where the meshes never do (as the built-in scene's link1–link3), and the link names
    /// are the same, so the box scene loads the matrix.
    ///
    /// # Errors
    /// As [`Scene::load`].
    pub fn load_for_acm(spec: &str) -> Result<Self> {
        Self::load_edited(spec, |f| {
            f.collision.acm = None;
            if f.collision.mesh_mode == MeshMode::Obb {
                f.collision.mesh_mode = MeshMode::ConvexHull;
            }
        })
    }

    fn load_edited(spec: &str, edit: impl FnOnce(&mut SceneFile)) -> Result<Self> {
        match spec.strip_prefix("builtin:") {
            Some(name) => Self::builtin(name),
            None => {
                let path = Path::new(spec);
                let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
                    path: path.to_owned(),
                    source,
                })?;
                let mut parsed: SceneFile =
                    toml::from_str(&text).map_err(|e| SceneError::Toml {
                        file: spec.to_owned(),
                        message: e.to_string(),
                    })?;
                edit(&mut parsed);
                Self::from_file(&parsed, spec, path.parent())
            }
        }
    }

    /// Parses a TOML scene. `file` names it in errors; `dir` resolves relative paths.
    ///
    /// # Errors
    /// [`SceneError::Toml`] for syntax errors and unknown keys, and the errors of
    /// [`Scene::from_file`].
    pub fn from_toml_str(text: &str, file: &str, dir: Option<&Path>) -> Result<Self> {
        let parsed: SceneFile = toml::from_str(text).map_err(|e| SceneError::Toml {
            file: file.to_owned(),
            message: e.to_string(),
        })?;
        Self::from_file(&parsed, file, dir)
    }

    /// Builds a scene from its parsed description.
    ///
    /// # Errors
    /// [`SceneError::Robot`] when an arm's URDF fails to load, [`SceneError::Invalid`] for
    /// bad sizes, duplicate names or unknown names in `allowed`, [`SceneError::Shape`].
    pub fn from_file(f: &SceneFile, file: &str, dir: Option<&Path>) -> Result<Self> {
        let invalid = |field: String, message: String| SceneError::Invalid {
            scene: file.to_owned(),
            field,
            message,
        };
        if f.arms.is_empty() {
            return Err(invalid(
                "arm".into(),
                "a scene needs at least one [[arm]]".into(),
            ));
        }
        let resolve = |p: &Path| match dir {
            Some(d) if p.is_relative() => d.join(p),
            _ => p.to_owned(),
        };
        let options = LoadOptions {
            package_paths: f
                .collision
                .package_paths
                .iter()
                .map(|p| resolve(p))
                .collect(),
        };
        let order = Self::role_order(f, file)?;
        let mut names = HashSet::new();
        let mut loaded: Vec<(String, Arc<RobotModel>)> = Vec::new();
        let mut arms = Vec::new();
        for i in order {
            let a = &f.arms[i];
            if !names.insert(a.name.clone()) {
                return Err(invalid(
                    format!("arm[{i}].name"),
                    format!("duplicate name '{}'", a.name),
                ));
            }
            for (k, v) in a.xyz.iter().chain(&a.rpy).enumerate() {
                if !v.is_finite() {
                    let which = if k < 3 { "xyz" } else { "rpy" };
                    return Err(invalid(
                        format!("arm[{i}].{which}"),
                        format!("{v} is not finite"),
                    ));
                }
            }
            let spec = if a.urdf.starts_with("builtin:") {
                a.urdf.clone()
            } else {
                resolve(Path::new(&a.urdf)).display().to_string()
            };
            let robot = match loaded.iter().find(|(s, _)| *s == spec) {
                Some((_, r)) => r.clone(),
                None => {
                    let r = Arc::new(load_robot(&spec, &options).map_err(|source| {
                        SceneError::Robot {
                            context: format!("scene {file}: arm '{}'", a.name),
                            source: Box::new(source),
                        }
                    })?);
                    loaded.push((spec, r.clone()));
                    r
                }
            };
            let robot = if a.limits.is_empty() {
                robot
            } else {
                let mut narrowed = (*robot).clone();
                for (joint, &[lo, hi]) in &a.limits {
                    let field = format!("arm[{i}].limits.{joint}");
                    let Some(j) = narrowed.joints.iter_mut().find(|j| j.name == *joint) else {
                        return Err(invalid(field, format!("no joint '{joint}' in {}", a.urdf)));
                    };
                    if j.dof_index.is_none() {
                        return Err(invalid(
                            field,
                            "not a movable joint with its own DoF (fixed or mimic)".into(),
                        ));
                    }
                    let (ulo, uhi) = (j.limits.lower, j.limits.upper);
                    if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= ulo && hi <= uhi) {
                        return Err(invalid(
                            field,
                            format!(
                                "[{lo}, {hi}] must be finite, rising and inside the URDF's [{ulo}, {uhi}]"
                            ),
                        ));
                    }
                    j.limits.lower = lo;
                    j.limits.upper = hi;
                }
                Arc::new(narrowed)
            };
            let end_link = match &a.end_link {
                Some(n) => robot.link_id(n).map_err(|source| SceneError::Robot {
                    context: format!("scene {file}: arm '{}' end_link", a.name),
                    source: Box::new(source),
                })?,
                None => robot.default_tip(),
            };
            if let Some(q) = &a.start {
                robot
                    .check_joints(q)
                    .map_err(|e| invalid(format!("arm[{i}].start"), e.to_string()))?;
            }
            arms.push(Arm {
                name: a.name.clone(),
                robot,
                world_from_base: isometry(a.xyz, a.rpy),
                end_link,
                displacement_bounds: Vec::new(),
                dof_joint_masks: Vec::new(),
                start: a.start.clone(),
            });
        }
        let mut statics = Vec::new();
        for (i, b) in f.boxes.iter().enumerate() {
            if !names.insert(b.name.clone()) {
                return Err(invalid(
                    format!("box[{i}].name"),
                    format!("duplicate name '{}'", b.name),
                ));
            }
            if b.size.iter().any(|&s| !(s.is_finite() && s > 0.0)) {
                return Err(invalid(
                    format!("box[{i}].size"),
                    format!("{:?}: sizes must be positive and finite", b.size),
                ));
            }
            if b.xyz.iter().chain(&b.rpy).any(|v| !v.is_finite()) {
                return Err(invalid(
                    format!("box[{i}].xyz/rpy"),
                    "values must be finite".into(),
                ));
            }
            statics.push(StaticBox {
                name: b.name.clone(),
                size: Vector3::from(b.size),
                world_from_box: isometry(b.xyz, b.rpy),
            });
        }
        let task = Self::task_of(f, &arms, file)?;
        let mut allowed: Vec<Allowed> = f
            .collision
            .allowed
            .iter()
            .enumerate()
            .map(|(i, p)| (p.clone(), "allowed", format!("collision.allowed[{i}]")))
            .collect();
        for (ai, a) in f.arms.iter().enumerate() {
            if let Some(srdf) = &a.srdf {
                let path = resolve(srdf);
                for (i, (x, y)) in crate::acm::read_srdf_disabled(&path)?
                    .into_iter()
                    .enumerate()
                {
                    allowed.push((
                        [format!("{}/{x}", a.name), format!("{}/{y}", a.name)],
                        "srdf",
                        format!("arm[{ai}].srdf {}: disable_collisions #{i}", path.display()),
                    ));
                }
            }
        }
        if let Some(acm) = &f.collision.acm {
            let path = resolve(acm);
            let m = crate::acm::AcmFile::read(&path)?;
            for (i, p) in m.pairs.into_iter().enumerate() {
                allowed.push((
                    [p.a, p.b],
                    p.reason.as_str(),
                    format!("collision.acm {}: disable[{i}]", path.display()),
                ));
            }
        }
        Self::assemble(
            f.name.clone(),
            arms,
            statics,
            &allowed,
            f.collision.mesh_mode,
            file,
            task,
        )
    }

    /// The order the file's arms are built in: by [`Role`] in a two-arm scene.
    fn role_order(f: &SceneFile, file: &str) -> Result<Vec<usize>> {
        let invalid = |field: String, message: String| SceneError::Invalid {
            scene: file.to_owned(),
            field,
            message,
        };
        let roles: Vec<Option<Role>> = f.arms.iter().map(|a| a.role).collect();
        if f.arms.len() != 2 {
            if let Some(i) = roles.iter().position(Option::is_some) {
                return Err(invalid(
                    format!("arm[{i}].role"),
                    format!("roles need a two-arm scene (this one has {})", f.arms.len()),
                ));
            }
            return Ok((0..f.arms.len()).collect());
        }
        match (roles[0], roles[1]) {
            (Some(a), Some(b)) if a == b => Err(invalid(
                "arm[1].role".into(),
                format!("both arms are '{a:?}': one must be other, one adaptive"),
            )),
            (Some(Role::Adaptive), _) | (_, Some(Role::Other)) => Ok(vec![1, 0]),
            _ => Ok(vec![0, 1]),
        }
    }

    /// The touch frame of a two-arm scene (`arms` ordered by role).
    fn task_of(f: &SceneFile, arms: &[Arm], file: &str) -> Result<Option<TaskRegion>> {
        let invalid = |field: &str, message: String| SceneError::Invalid {
            scene: file.to_owned(),
            field: field.into(),
            message,
        };
        if arms.len() != 2 {
            return match f.task {
                Some(_) => Err(invalid(
                    "task",
                    format!("a task needs a two-arm scene (this one has {})", arms.len()),
                )),
                None => Ok(None),
            };
        }
        let a = arms[OTHER].world_from_base.translation.vector;
        let b = arms[ADAPTIVE].world_from_base.translation.vector;
        let c = (a + b) * 0.5;
        let region = match &f.task {
            None => TaskRegion {
                centre: [c.x, c.y],
                half: TaskRegion::default_half(),
                z: TaskRegion::default_z(),
            },
            Some(t) => TaskRegion {
                centre: t.region_centre.unwrap_or([c.x, c.y]),
                half: t.region_half,
                z: t.region_z,
            },
        };
        let [cx, cy] = region.centre;
        if ![cx, cy]
            .iter()
            .chain(&region.half)
            .chain(&region.z)
            .all(|v| v.is_finite())
        {
            return Err(invalid(
                "task",
                format!("{region:?}: values must be finite"),
            ));
        }
        if region.half.iter().any(|&h| h < 0.0) || region.z[0] > region.z[1] {
            return Err(invalid(
                "task",
                format!(
                    "region_half {:?} must not be negative and region_z {:?} must rise",
                    region.half, region.z
                ),
            ));
        }
        Ok(Some(region))
    }

    /// Where arm `arm` starts an episode: the scene file's `start`, or else turned away from
    /// the other arm about its first joint (−1.2 rad for the `other` arm, +1.2 for the
    /// adaptive one) with the rest of sera's Manipulator-H start (−0.3, 0.6, 0, 0.3, 0) for
    /// a 6-DoF arm, or every other joint at 0 — each clamped to the joint's limits.
    ///
    /// # Panics
    /// For an arm index out of range.
    pub fn start_configuration(&self, arm: usize) -> Vec<f64> {
        let a = &self.arms[arm];
        if let Some(q) = &a.start {
            return q.clone();
        }
        let limits = a.robot.dof_limits();
        let turn = if arm == OTHER { -1.2 } else { 1.2 };
        let rest: &[f64] = if limits.len() == 6 {
            &[-0.3, 0.6, 0.0, 0.3, 0.0]
        } else {
            &[]
        };
        limits
            .iter()
            .enumerate()
            .map(|(k, &(lo, hi))| {
                let v = match k {
                    0 => turn,
                    _ => rest.get(k - 1).copied().unwrap_or(0.0),
                };
                v.clamp(lo.min(hi), hi.max(lo))
            })
            .collect()
    }

    /// The touch frame.
    ///
    /// # Errors
    /// [`SceneError::Invalid`] when the scene is not a two-arm scene (which has none).
    pub fn task_region(&self) -> Result<TaskRegion> {
        self.task.ok_or_else(|| SceneError::Invalid {
            scene: self.name.clone(),
            field: "task".into(),
            message: format!(
                "a task (roles, touch frame) needs a two-arm scene; this one has {} arm(s)",
                self.arms.len()
            ),
        })
    }

    fn assemble(
        name: String,
        mut arms: Vec<Arm>,
        statics: Vec<StaticBox>,
        allowed: &[Allowed],
        mesh_mode: MeshMode,
        file: &str,
        task: Option<TaskRegion>,
    ) -> Result<Self> {
        let mut bodies = Vec::new();
        for (ai, arm) in arms.iter_mut().enumerate() {
            let robot = &arm.robot;
            let mut reach = vec![0.0f64; robot.links.len()];
            for (li, link) in robot.links.iter().enumerate() {
                for c in &link.collisions {
                    let body = Body::from_geometry(
                        Owner::Arm {
                            arm: ai,
                            link: LinkId(li),
                        },
                        &link.name,
                        c.link_from_geometry,
                        &c.geometry,
                        mesh_mode,
                    )?;
                    let mut body = body;
                    for j in robot.chain_to(LinkId(li)) {
                        let joint = &robot.joints[j.0];
                        let dof = joint.dof_index.or_else(|| {
                            joint.mimic.and_then(|m| robot.joints[m.master.0].dof_index)
                        });
                        if let Some(d) = dof.filter(|&d| d < 64) {
                            body.dof_mask |= 1 << d;
                        }
                        if dof.is_some() {
                            body.joint_mask |= if robot.joints.len() <= 64 {
                                1 << j.0
                            } else {
                                u64::MAX
                            };
                        }
                    }
                    let center_in_link = body.frame_from_shape * body.sphere_center;
                    reach[li] = reach[li].max(center_in_link.coords.norm() + body.sphere_radius);
                    bodies.push(body);
                }
            }
            arm.displacement_bounds = robot.displacement_bounds(&reach);
            arm.dof_joint_masks = vec![0; robot.dof()];
            for (j, joint) in robot.joints.iter().enumerate() {
                let dof = joint
                    .dof_index
                    .or_else(|| joint.mimic.and_then(|m| robot.joints[m.master.0].dof_index));
                if let Some(d) = dof {
                    arm.dof_joint_masks[d] |= if robot.joints.len() <= 64 {
                        1 << j
                    } else {
                        u64::MAX
                    };
                }
            }
        }
        for (si, s) in statics.iter().enumerate() {
            bodies.push(Body::new(
                Owner::Static { index: si },
                s.world_from_box,
                SharedShape::cuboid(s.size.x / 2.0, s.size.y / 2.0, s.size.z / 2.0),
                format!("box {}x{}x{}", s.size.x, s.size.y, s.size.z),
            ));
        }
        let mut scene = Self {
            name,
            arms,
            statics,
            bodies,
            pairs: Vec::new(),
            excluded: Vec::new(),
            far_pairs: Vec::new(),
            collision_order: Vec::new(),
            task,
            mesh_mode,
        };
        let mut allowed_set = std::collections::HashMap::new();
        for ([a, b], why, field) in allowed {
            for n in [a, b] {
                if !scene.has_ref(n) {
                    return Err(SceneError::Invalid {
                        scene: file.to_owned(),
                        field: field.clone(),
                        message: format!("'{n}' names no arm link or box"),
                    });
                }
            }
            allowed_set.entry((a.clone(), b.clone())).or_insert(*why);
            allowed_set.entry((b.clone(), a.clone())).or_insert(*why);
        }
        let base: Vec<Vec<LinkId>> = scene.arms.iter().map(|a| a.robot.base_links()).collect();
        let reach = scene.reach_spheres();
        let mut excluded_seen = HashSet::new();
        let n = scene.bodies.len();
        for i in 0..n {
            for j in i + 1..n {
                let (oa, ob) = (scene.bodies[i].owner, scene.bodies[j].owner);
                let kind = match (oa, ob) {
                    (Owner::Static { .. }, Owner::Static { .. }) => continue,
                    (Owner::Arm { arm: x, .. }, Owner::Arm { arm: y, .. }) if x == y => {
                        PairKind::SelfCollision
                    }
                    (Owner::Arm { .. }, Owner::Arm { .. }) => PairKind::ArmArm,
                    _ => PairKind::ArmStatic,
                };
                let (ra, rb) = (scene.owner_ref(oa), scene.owner_ref(ob));
                let reason = match (kind, oa, ob) {
                    _ if allowed_set.contains_key(&(ra.to_string(), rb.to_string())) => {
                        allowed_set.get(&(ra.to_string(), rb.to_string())).copied()
                    }
                    (
                        PairKind::SelfCollision,
                        Owner::Arm { arm, link: la },
                        Owner::Arm { link: lb, .. },
                    ) => {
                        let robot = &scene.arms[arm].robot;
                        if la == lb {
                            continue;
                        } else if robot.adjacent(la, lb) {
                            Some("adjacent")
                        } else if base[arm].contains(&la) && base[arm].contains(&lb) {
                            Some("base")
                        } else {
                            None
                        }
                    }
                    (PairKind::ArmStatic, Owner::Arm { arm, link }, _)
                    | (PairKind::ArmStatic, _, Owner::Arm { arm, link }) => {
                        base[arm].contains(&link).then_some("base")
                    }
                    _ => None,
                };
                let reason = reason.or_else(|| {
                    let ((ca, ra), (cb, rb)) = (reach[i], reach[j]);
                    let gap = (ca - cb).norm() - ra - rb;
                    (gap > 0.0).then(|| {
                        scene.far_pairs.push((Pair { a: i, b: j, kind }, gap));
                        "out_of_reach"
                    })
                });
                match reason {
                    Some(r) => {
                        if excluded_seen.insert((ra.clone(), rb.clone())) {
                            scene.excluded.push((ra, rb, r));
                        }
                    }
                    None => scene.pairs.push(Pair { a: i, b: j, kind }),
                }
            }
        }
        // Arm–arm pairs first: they are what a dual-arm query is most often about.
        scene.pairs.sort_by_key(|p| match p.kind {
            PairKind::ArmArm => 0,
            PairKind::SelfCollision => 1,
            PairKind::ArmStatic => 2,
        });
        scene.collision_order = crate::query::collision_order(&scene, COLLISION_ORDER_SAMPLES);
        Ok(scene)
    }

    /// For every body, a fixed sphere `(centre, radius)` that contains it in *every*
    /// configuration within the joint limits: centred on the first movable joint of its
    /// chain, with the lever-arm length of [`RobotModel::displacement_bounds`]'s argument.
    /// Pairs whose spheres are apart can never collide and are not checked.
    fn reach_spheres(&self) -> Vec<(nalgebra::Point3<f64>, f64)> {
        let mut zero_poses: Vec<Vec<Isometry3<f64>>> = Vec::new();
        for arm in &self.arms {
            let mut poses = vec![Isometry3::identity(); arm.robot.links.len()];
            let q0: Vec<f64> = arm
                .robot
                .dof_limits()
                .iter()
                .map(|&(lo, hi)| 0.0f64.clamp(lo.min(hi), hi.max(lo)))
                .collect();
            arm.robot
                .fk_into_with_base(&arm.world_from_base, &q0, &mut poses);
            zero_poses.push(poses);
        }
        self.bodies
            .iter()
            .map(|b| {
                let center_in_frame = b.frame_from_shape * b.sphere_center;
                match b.owner {
                    Owner::Static { .. } => (center_in_frame, b.sphere_radius),
                    Owner::Arm { arm, link } => {
                        let robot = &self.arms[arm].robot;
                        let chain = robot.chain_to(link);
                        let first = chain
                            .iter()
                            .position(|j| robot.joints[j.0].kind.is_movable());
                        let poses = &zero_poses[arm];
                        match first {
                            None => (poses[link.0] * center_in_frame, b.sphere_radius),
                            Some(k) => {
                                let joint = &robot.joints[chain[k].0];
                                let anchor = poses[joint.parent.0] * joint.parent_from_joint;
                                let mut radius = center_in_frame.coords.norm() + b.sphere_radius;
                                for (m, jid) in chain[k..].iter().enumerate() {
                                    let j = &robot.joints[jid.0];
                                    if m > 0 {
                                        radius += j.parent_from_joint.translation.vector.norm();
                                    }
                                    if j.kind == sera_robot::JointKind::Prismatic {
                                        radius += j.limits.lower.abs().max(j.limits.upper.abs());
                                    }
                                }
                                (anchor.translation.vector.into(), radius)
                            }
                        }
                    }
                }
            })
            .collect()
    }

    /// A 16-hex-digit digest of everything that shapes what the scene computes: each arm's
    /// robot (links, their geometry and meshes' vertices, joints, limits, axes), its base
    /// pose and end link, the static boxes, the collision bodies, the pairs checked and
    /// excluded, and the task region. The URDF's own path is left out (the resolved mesh
    /// paths are in, with the meshes). Used to refuse resuming a dataset of one scene with
    /// another.
    pub fn fingerprint(&self) -> String {
        use std::fmt::Write as _;
        /// FNV-1a over whatever is written into it (no string is built: meshes are long).
        struct Fnv(u64);
        impl std::fmt::Write for Fnv {
            fn write_str(&mut self, s: &str) -> std::fmt::Result {
                for b in s.bytes() {
                    self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
                }
                Ok(())
            }
        }
        let mut h = Fnv(0xcbf2_9ce4_8422_2325);
        let _ = write!(h, "{:?}", self.name);
        for a in &self.arms {
            let r = &a.robot;
            let _ = write!(
                h,
                "|{:?}{:?}{:?}{:?}{:?}{:?}{:?}{:?}",
                a.name,
                a.world_from_base,
                a.end_link,
                r.name,
                r.links,
                r.joints,
                r.root,
                r.dof_joints
            );
        }
        for b in &self.bodies {
            let _ = write!(
                h,
                "|{:?}{:?}{:?}{:?}",
                b.owner, b.frame_from_shape, b.description, b.sphere_radius
            );
        }
        let _ = write!(
            h,
            "|{:?}{:?}{:?}{:?}",
            self.statics, self.pairs, self.excluded, self.task
        );
        format!("{:016x}", h.0)
    }

    /// The same scene with only arm `arm` (and every static box): for checks of one arm
    /// against the table and itself, e.g. the edges of arm_2's roadmap. The allowed pairs of
    /// that arm carry over.
    ///
    /// # Errors
    /// [`SceneError::Invalid`] for an arm index out of range.
    pub fn only_arm(&self, arm: usize) -> Result<Self> {
        let kept = self
            .arms
            .get(arm)
            .cloned()
            .ok_or_else(|| SceneError::Invalid {
                scene: self.name.clone(),
                field: "arm".into(),
                message: format!("no arm {arm} (the scene has {})", self.arms.len()),
            })?;
        let name = kept.name.clone();
        let allowed: Vec<Allowed> = self
            .excluded
            .iter()
            .filter(|(a, b, why)| {
                matches!(*why, "allowed" | "srdf" | "default" | "always" | "never")
                    && [a, b]
                        .iter()
                        .all(|r| r.arm.as_deref().is_none_or(|n| n == name))
            })
            .map(|(a, b, why)| {
                (
                    [a.to_string(), b.to_string()],
                    *why,
                    format!("excluded ({why})"),
                )
            })
            .collect();
        // Rebuild without the link-length bounds of the removed arms.
        let mut one = kept;
        one.displacement_bounds = Vec::new();
        Self::assemble(
            format!("{}:{}", self.name, name),
            vec![one],
            self.statics.clone(),
            &allowed,
            self.mesh_mode,
            &self.name,
            None,
        )
    }

    fn has_ref(&self, name: &str) -> bool {
        self.statics.iter().any(|s| s.name == name)
            || name.split_once('/').is_some_and(|(arm, link)| {
                self.arms
                    .iter()
                    .any(|a| a.name == arm && a.robot.link_id(link).is_ok())
            })
    }

    /// The report name of a body owner.
    pub fn owner_ref(&self, owner: Owner) -> LinkRef {
        match owner {
            Owner::Arm { arm, link } => LinkRef {
                arm: Some(self.arms[arm].name.clone()),
                name: self.arms[arm].robot.links[link.0].name.clone(),
            },
            Owner::Static { index } => LinkRef {
                arm: None,
                name: self.statics[index].name.clone(),
            },
        }
    }

    /// Checks one joint vector per arm (length, finite, limits), naming the arm.
    ///
    /// # Errors
    /// [`SceneError::ArmCount`] or [`SceneError::Robot`] naming the arm and joint.
    pub fn check_joints(&self, qs: &[&[f64]]) -> Result<()> {
        if qs.len() != self.arms.len() {
            return Err(SceneError::ArmCount {
                expected: self.arms.len(),
                got: qs.len(),
            });
        }
        for (arm, q) in self.arms.iter().zip(qs) {
            arm.robot
                .check_joints(q)
                .map_err(|source| SceneError::Robot {
                    context: format!("arm '{}'", arm.name),
                    source: Box::new(source),
                })?;
        }
        Ok(())
    }
}
