//! Loading a [`RobotModel`] from URDF.
//!
//! Two passes, on purpose: `roxmltree` first checks that the text is well-formed XML and
//! that the elements sera relies on are present and numeric, so an error can name the file,
//! the line and the element; then `urdf-rs` reads the data model. Mesh paths are resolved
//! relative to the URDF's folder, `package://PKG/…` against a search path (plus
//! `ROS_PACKAGE_PATH`), and `file://` as an absolute path.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use crate::error::{Result, RobotError};
use crate::mesh::load_mesh;
use crate::model::{
    Collision, Geometry, Joint, JointId, JointKind, JointLimits, Link, LinkId, Mimic, RobotModel,
};

/// How to load a URDF.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Folders searched for `package://PKG/...` mesh paths: `DIR/PKG/...`, or `DIR/...`
    /// when `DIR`'s own name is `PKG`. `ROS_PACKAGE_PATH` is searched after these.
    pub package_paths: Vec<PathBuf>,
}

/// Reads and validates a URDF file.
///
/// # Errors
/// [`RobotError::Io`], [`RobotError::UrdfXml`], [`RobotError::UrdfInvalid`],
/// [`RobotError::MeshNotFound`] or [`RobotError::MeshParse`].
pub fn load_urdf_file(path: &Path, options: &LoadOptions) -> Result<RobotModel> {
    let text = std::fs::read_to_string(path).map_err(|source| RobotError::Io {
        path: path.to_owned(),
        source,
    })?;
    let dir = path.parent().map(Path::to_owned).unwrap_or_default();
    parse_urdf(&text, &path.display().to_string(), Some(&dir), options)
}

/// Parses URDF text. `file` names it in errors; `base_dir` resolves relative mesh paths
/// (`None`: a relative mesh path is an error).
///
/// # Errors
/// As [`load_urdf_file`], without `Io` for the URDF itself.
pub fn parse_urdf(
    text: &str,
    file: &str,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Result<RobotModel> {
    let lines = prevalidate(text, file)?;
    let robot = urdf_rs::read_from_string(text).map_err(|e| RobotError::UrdfInvalid {
        file: file.to_owned(),
        line: 0,
        element: "<robot>".into(),
        message: e.to_string(),
    })?;
    build(robot, file, base_dir, options, &lines)
}

/// Line numbers of `<link>` and `<joint>` elements by name, for later error messages.
#[derive(Default)]
struct Lines {
    link: HashMap<String, u32>,
    joint: HashMap<String, u32>,
}

fn prevalidate(text: &str, file: &str) -> Result<Lines> {
    let doc = roxmltree::Document::parse(text).map_err(|e| {
        let pos = e.pos();
        RobotError::UrdfXml {
            file: file.to_owned(),
            line: pos.row,
            column: pos.col,
            message: e.to_string(),
        }
    })?;
    let line_of = |n: roxmltree::Node| doc.text_pos_at(n.range().start).row;
    let invalid = |n: roxmltree::Node, element: String, message: String| RobotError::UrdfInvalid {
        file: file.to_owned(),
        line: line_of(n),
        element,
        message,
    };
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(invalid(
            root,
            format!("<{}>", root.tag_name().name()),
            "the root element must be <robot>".into(),
        ));
    }
    if root.attribute("name").is_none() {
        return Err(invalid(
            root,
            "<robot>".into(),
            "missing attribute 'name'".into(),
        ));
    }
    let mut lines = Lines::default();
    for n in root.children().filter(|n| n.is_element()) {
        let tag = n.tag_name().name();
        if tag != "link" && tag != "joint" {
            continue;
        }
        let Some(name) = n.attribute("name") else {
            return Err(invalid(
                n,
                format!("<{tag}>"),
                "missing attribute 'name'".into(),
            ));
        };
        let element = format!("<{tag} name=\"{name}\">");
        let map = if tag == "link" {
            &mut lines.link
        } else {
            &mut lines.joint
        };
        if map.insert(name.to_owned(), line_of(n)).is_some() {
            return Err(invalid(
                n,
                element,
                format!("duplicate {tag} name '{name}'"),
            ));
        }
        // Numeric attributes anywhere below must parse: a typo must not become a 0.
        for d in n.descendants().filter(|d| d.is_element()) {
            for a in d.attributes() {
                let numeric = matches!(
                    (d.tag_name().name(), a.name()),
                    ("origin", "xyz" | "rpy")
                        | ("axis", "xyz")
                        | ("box", "size")
                        | ("mesh", "scale")
                        | (
                            _,
                            "radius" | "length" | "lower" | "upper" | "velocity" | "effort"
                        )
                        | ("mimic", "multiplier" | "offset")
                        | ("mass", "value")
                        | ("color", "rgba")
                        | (
                            "inertia" | "dynamics" | "safety_controller" | "calibration",
                            _
                        )
                );
                if numeric
                    && a.value()
                        .split_whitespace()
                        .any(|t| t.parse::<f64>().map_or(true, |v| !v.is_finite()))
                {
                    return Err(invalid(
                        d,
                        format!("{element} <{}>", d.tag_name().name()),
                        format!(
                            "attribute '{}' = \"{}\" is not a finite number",
                            a.name(),
                            a.value()
                        ),
                    ));
                }
            }
        }
        if tag == "joint" {
            let jtype = n.attribute("type").unwrap_or("");
            if !matches!(jtype, "fixed" | "revolute" | "continuous" | "prismatic") {
                return Err(invalid(
                    n,
                    element,
                    format!(
                        "joint type '{jtype}' is not supported (fixed, revolute, continuous, prismatic)"
                    ),
                ));
            }
            for part in ["parent", "child"] {
                let ok = n
                    .children()
                    .any(|c| c.has_tag_name(part) && c.attribute("link").is_some());
                if !ok {
                    return Err(invalid(
                        n,
                        element,
                        format!("missing <{part} link=\"...\"/>"),
                    ));
                }
            }
            if matches!(jtype, "revolute" | "prismatic") {
                let limit = n.children().find(|c| c.has_tag_name("limit"));
                match limit {
                    None => {
                        return Err(invalid(
                            n,
                            element,
                            format!("a {jtype} joint needs <limit lower upper velocity effort>"),
                        ))
                    }
                    Some(l) if l.attribute("velocity").is_none() => {
                        return Err(invalid(l, element, "<limit> needs 'velocity'".into()))
                    }
                    Some(l) => {
                        // Parsed and finite (checked above); a joint that cannot move, or
                        // one with a negative effort, is a typo, not a robot.
                        let num =
                            |a: &str| l.attribute(a).and_then(|v| v.trim().parse::<f64>().ok());
                        if let Some(v) = num("velocity").filter(|v| *v <= 0.0) {
                            return Err(invalid(
                                l,
                                element,
                                format!("<limit> velocity = {v}: must be > 0 (rad/s or m/s)"),
                            ));
                        }
                        if let Some(e) = num("effort").filter(|e| *e < 0.0) {
                            return Err(invalid(
                                l,
                                element,
                                format!("<limit> effort = {e}: must be >= 0"),
                            ));
                        }
                    }
                }
            }
        }
        if tag == "link" {
            for g in n.descendants().filter(|d| d.has_tag_name("geometry")) {
                let Some(shape) = g.children().find(|c| c.is_element()) else {
                    return Err(invalid(
                        g,
                        format!("{element} <geometry>"),
                        "empty <geometry>".into(),
                    ));
                };
                let required: &[&str] = match shape.tag_name().name() {
                    "box" => &["size"],
                    "sphere" => &["radius"],
                    "cylinder" | "capsule" => &["radius", "length"],
                    "mesh" => &["filename"],
                    other => {
                        return Err(invalid(
                            shape,
                            format!("{element} <{other}>"),
                            "unknown geometry (box, sphere, cylinder, capsule, mesh)".into(),
                        ))
                    }
                };
                for r in required {
                    if shape.attribute(*r).is_none() {
                        return Err(invalid(
                            shape,
                            format!("{element} <{}>", shape.tag_name().name()),
                            format!("missing attribute '{r}'"),
                        ));
                    }
                }
            }
        }
    }
    Ok(lines)
}

fn isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

fn build(
    robot: urdf_rs::Robot,
    file: &str,
    base_dir: Option<&Path>,
    options: &LoadOptions,
    lines: &Lines,
) -> Result<RobotModel> {
    let invalid_joint = |name: &str, message: String| RobotError::UrdfInvalid {
        file: file.to_owned(),
        line: lines.joint.get(name).copied().unwrap_or(0),
        element: format!("<joint name=\"{name}\">"),
        message,
    };
    let link_index: HashMap<&str, usize> = robot
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| (l.name.as_str(), i))
        .collect();
    let joint_index: HashMap<&str, usize> = robot
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.as_str(), i))
        .collect();

    // One copy per (file, scale): links that reuse a mesh share it.
    let mut mesh_cache: HashMap<(PathBuf, [u64; 3]), Arc<crate::mesh::TriangleMesh>> =
        HashMap::new();
    let mut links = Vec::with_capacity(robot.links.len());
    for l in &robot.links {
        let mut collisions = Vec::new();
        for c in &l.collision {
            let geometry = match &c.geometry {
                urdf_rs::Geometry::Box { size } => Geometry::Box {
                    half_extents: Vector3::new(size[0], size[1], size[2]) * 0.5,
                },
                urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius: *radius },
                urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Mesh { filename, scale } => {
                    let path = resolve_mesh(filename, base_dir, options).map_err(|tried| {
                        RobotError::MeshNotFound {
                            file: file.to_owned(),
                            link: l.name.clone(),
                            mesh: filename.clone(),
                            tried,
                        }
                    })?;
                    let scale = scale.map(|s| s.0).unwrap_or([1.0; 3]);
                    let key = (path.clone(), scale.map(f64::to_bits));
                    let mesh = match mesh_cache.get(&key) {
                        Some(m) => m.clone(),
                        None => {
                            let m = Arc::new(load_mesh(&path, scale)?);
                            mesh_cache.insert(key, m.clone());
                            m
                        }
                    };
                    Geometry::Mesh { path, mesh }
                }
            };
            let bad = match &geometry {
                Geometry::Box { half_extents } => half_extents.iter().any(|&h| h <= 0.0),
                Geometry::Sphere { radius } => *radius <= 0.0,
                Geometry::Cylinder { radius, length } | Geometry::Capsule { radius, length } => {
                    *radius <= 0.0 || *length < 0.0
                }
                Geometry::Mesh { .. } => false,
            };
            if bad {
                return Err(RobotError::UrdfInvalid {
                    file: file.to_owned(),
                    line: lines.link.get(&l.name).copied().unwrap_or(0),
                    element: format!("<link name=\"{}\"> <collision>", l.name),
                    message: "geometry sizes must be positive".into(),
                });
            }
            collisions.push(Collision {
                name: c.name.clone(),
                link_from_geometry: isometry(&c.origin),
                geometry,
            });
        }
        links.push(Link {
            name: l.name.clone(),
            parent_joint: None,
            collisions,
        });
    }

    let mut joints = Vec::with_capacity(robot.joints.len());
    for (ji, j) in robot.joints.iter().enumerate() {
        let kind = match j.joint_type {
            urdf_rs::JointType::Fixed => JointKind::Fixed,
            urdf_rs::JointType::Revolute => JointKind::Revolute,
            urdf_rs::JointType::Continuous => JointKind::Continuous,
            urdf_rs::JointType::Prismatic => JointKind::Prismatic,
            ref other => {
                return Err(invalid_joint(
                    &j.name,
                    format!("joint type {other:?} is not supported"),
                ))
            }
        };
        let parent = *link_index.get(j.parent.link.as_str()).ok_or_else(|| {
            invalid_joint(
                &j.name,
                format!("parent link '{}' does not exist", j.parent.link),
            )
        })?;
        let child = *link_index.get(j.child.link.as_str()).ok_or_else(|| {
            invalid_joint(
                &j.name,
                format!("child link '{}' does not exist", j.child.link),
            )
        })?;
        if let Some(prev) = links[child].parent_joint {
            return Err(invalid_joint(
                &j.name,
                format!(
                    "link '{}' already has parent joint '{}' (a URDF is a tree)",
                    j.child.link, robot.joints[prev.0].name
                ),
            ));
        }
        links[child].parent_joint = Some(JointId(ji));
        let axis_v = Vector3::from(j.axis.xyz.0);
        let axis = if kind.is_movable() {
            Unit::try_new(axis_v, 1e-12)
                .ok_or_else(|| invalid_joint(&j.name, "axis has zero length".into()))?
        } else {
            Vector3::x_axis()
        };
        let limits = match kind {
            JointKind::Fixed => JointLimits {
                lower: 0.0,
                upper: 0.0,
                velocity: 0.0,
                effort: 0.0,
            },
            JointKind::Continuous => JointLimits {
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                velocity: if j.limit.velocity > 0.0 {
                    j.limit.velocity
                } else {
                    f64::INFINITY
                },
                effort: j.limit.effort,
            },
            _ => {
                if j.limit.lower > j.limit.upper {
                    return Err(invalid_joint(
                        &j.name,
                        format!("limit lower {} > upper {}", j.limit.lower, j.limit.upper),
                    ));
                }
                JointLimits {
                    lower: j.limit.lower,
                    upper: j.limit.upper,
                    velocity: j.limit.velocity,
                    effort: j.limit.effort,
                }
            }
        };
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            parent: LinkId(parent),
            child: LinkId(child),
            parent_from_joint: isometry(&j.origin),
            axis,
            limits,
            mimic: None,
            dof_index: None,
        });
    }

    // Mimic: resolve chains to a non-mimic master.
    for (ji, j) in robot.joints.iter().enumerate() {
        let Some(m) = &j.mimic else { continue };
        let mut multiplier = m.multiplier.unwrap_or(1.0);
        let mut offset = m.offset.unwrap_or(0.0);
        let mut master = *joint_index.get(m.joint.as_str()).ok_or_else(|| {
            invalid_joint(&j.name, format!("mimic joint '{}' does not exist", m.joint))
        })?;
        let mut hops = 0;
        while let Some(mm) = &robot.joints[master].mimic {
            hops += 1;
            if hops > robot.joints.len() {
                return Err(invalid_joint(&j.name, "mimic joints form a cycle".into()));
            }
            let k = mm.multiplier.unwrap_or(1.0);
            offset += multiplier * mm.offset.unwrap_or(0.0);
            multiplier *= k;
            master = *joint_index.get(mm.joint.as_str()).ok_or_else(|| {
                invalid_joint(
                    &robot.joints[master].name,
                    format!("mimic joint '{}' does not exist", mm.joint),
                )
            })?;
        }
        if !joints[master].kind.is_movable() || !joints[ji].kind.is_movable() {
            return Err(invalid_joint(
                &j.name,
                "mimic needs two movable joints".into(),
            ));
        }
        joints[ji].mimic = Some(Mimic {
            master: JointId(master),
            multiplier,
            offset,
        });
    }
    let mut dof_joints = Vec::new();
    for (ji, j) in joints.iter_mut().enumerate() {
        if j.kind.is_movable() && j.mimic.is_none() {
            j.dof_index = Some(dof_joints.len());
            dof_joints.push(JointId(ji));
        }
    }

    let roots: Vec<usize> = (0..links.len())
        .filter(|&i| links[i].parent_joint.is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(RobotError::UrdfInvalid {
                file: file.to_owned(),
                line: 0,
                element: "<robot>".into(),
                message: if links.is_empty() {
                    "no <link> elements".into()
                } else {
                    "no root link: the joints form a cycle".into()
                },
            })
        }
        many => {
            return Err(RobotError::UrdfInvalid {
                file: file.to_owned(),
                line: 0,
                element: "<robot>".into(),
                message: format!(
                    "{} root links ({}): every link but one must be some joint's child",
                    many.len(),
                    many.iter()
                        .map(|&i| links[i].name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            })
        }
    };
    // Topological order of joints (breadth-first from the root).
    let mut topo_joints = Vec::with_capacity(joints.len());
    let mut frontier = vec![root];
    while let Some(l) = frontier.pop() {
        for (ji, j) in joints.iter().enumerate() {
            if j.parent.0 == l {
                topo_joints.push(JointId(ji));
                frontier.push(j.child.0);
            }
        }
    }
    if topo_joints.len() != joints.len() {
        return Err(RobotError::UrdfInvalid {
            file: file.to_owned(),
            line: 0,
            element: "<robot>".into(),
            message: "some joints are not reachable from the root link (a cycle)".into(),
        });
    }
    let mut model = RobotModel {
        name: robot.name,
        source: file.to_owned(),
        links,
        joints,
        root: LinkId(root),
        dof_joints,
        fk_plan: Vec::new(),
    };
    model.fk_plan = crate::fk::plan(&model, &topo_joints);
    Ok(model)
}

/// Resolves a URDF mesh filename; on failure returns the list of tried paths.
fn resolve_mesh(
    filename: &str,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> std::result::Result<PathBuf, String> {
    let mut tried = Vec::new();
    if let Some(rest) = filename.strip_prefix("package://") {
        let (pkg, sub) = rest.split_once('/').unwrap_or((rest, ""));
        let mut dirs = options.package_paths.clone();
        if let Some(env) = std::env::var_os("ROS_PACKAGE_PATH") {
            dirs.extend(std::env::split_paths(&env));
        }
        for d in dirs {
            let a = d.join(pkg).join(sub);
            if a.is_file() {
                return Ok(a);
            }
            tried.push(a.display().to_string());
            if d.file_name().and_then(|n| n.to_str()) == Some(pkg) {
                let b = d.join(sub);
                if b.is_file() {
                    return Ok(b);
                }
                tried.push(b.display().to_string());
            }
        }
        if tried.is_empty() {
            tried.push("no package search path given (LoadOptions::package_paths, --package-path or ROS_PACKAGE_PATH)".into());
        }
        return Err(tried.join(", "));
    }
    let plain = filename.strip_prefix("file://").unwrap_or(filename);
    let p = Path::new(plain);
    let candidate = if p.is_absolute() {
        p.to_owned()
    } else if let Some(b) = base_dir {
        b.join(p)
    } else {
        return Err(format!(
            "relative path '{plain}' but the URDF has no folder (loaded from text)"
        ));
    };
    if candidate.is_file() {
        Ok(candidate)
    } else {
        tried.push(candidate.display().to_string());
        Err(tried.join(", "))
    }
}
