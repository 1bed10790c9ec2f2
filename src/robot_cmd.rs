//! `sera fk` and `sera ik`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use sera_robot::{load_robot, IkSettings, IkSolver, IkTarget, LoadOptions, RobotModel};
use serde_json::json;

use crate::input::{parse3, parse_list, print_json, xyzw};

/// Which robot.
#[derive(Debug, Args)]
pub struct RobotArgs {
    /// `builtin:manipulator_h` or a URDF path.
    #[arg(long, default_value = "builtin:manipulator_h")]
    pub robot: String,
    /// Folder searched for `package://` mesh paths (repeatable).
    #[arg(long = "package-path")]
    pub package_paths: Vec<PathBuf>,
}

impl RobotArgs {
    fn load(&self) -> Result<RobotModel> {
        let options = LoadOptions {
            package_paths: self.package_paths.clone(),
        };
        load_robot(&self.robot, &options).with_context(|| format!("loading robot {}", self.robot))
    }
}

/// `sera fk`.
#[derive(Debug, Args)]
pub struct FkArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// Joint values, comma-separated, in DoF order (or all movable joints incl. mimic).
    #[arg(long, allow_hyphen_values = true)]
    q: String,
    /// Print JSON shaped like `fk_reference.json`.
    #[arg(long)]
    json: bool,
}

/// `sera fk`: every link pose.
pub fn fk(a: &FkArgs) -> Result<()> {
    let robot = a.robot.load()?;
    let q_in = parse_list("--q", &a.q)?;
    let q = robot.dof_from_any(&q_in)?;
    let poses = robot.fk(&q)?;
    if a.json {
        let mut links = serde_json::Map::new();
        for (l, p) in robot.links.iter().zip(&poses) {
            let t = p.translation.vector;
            links.insert(
                l.name.clone(),
                json!({"xyz": [t.x, t.y, t.z], "xyzw": xyzw(&p.rotation)}),
            );
        }
        return print_json(&json!({
            "robot": robot.name,
            "joint_names": robot.dof_names(),
            "q": q,
            "links": links,
        }));
    }
    println!("robot {} ({} DoF), q = {:?}", robot.name, robot.dof(), q);
    println!(
        "{:<16} {:>10} {:>10} {:>10}   quaternion xyzw",
        "link", "x", "y", "z"
    );
    for (l, p) in robot.links.iter().zip(&poses) {
        let t = p.translation.vector;
        let r = xyzw(&p.rotation);
        println!(
            "{:<16} {:>10.6} {:>10.6} {:>10.6}   {:.6} {:.6} {:.6} {:.6}",
            l.name, t.x, t.y, t.z, r[0], r[1], r[2], r[3]
        );
    }
    Ok(())
}

/// `sera ik`.
#[derive(Debug, Args)]
pub struct IkArgs {
    #[command(flatten)]
    robot: RobotArgs,
    /// Target position x,y,z (m) in the robot's root frame.
    #[arg(long, allow_hyphen_values = true)]
    xyz: String,
    /// Optional target orientation roll,pitch,yaw (rad) of the tip link.
    #[arg(long, allow_hyphen_values = true)]
    rpy: Option<String>,
    /// Start configuration (DoF order); the solution nearest to it is returned. Default 0.
    #[arg(long, allow_hyphen_values = true)]
    start: Option<String>,
    /// Tip link (default: the deepest link).
    #[arg(long)]
    tip: Option<String>,
    /// Seed of the restart draws.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

/// `sera ik`: a joint vector or a clear "unreachable" error.
pub fn ik(a: &IkArgs) -> Result<()> {
    let robot = a.robot.load()?;
    let tip = match &a.tip {
        Some(t) => robot.link_id(t)?,
        None => robot.default_tip(),
    };
    let p = parse3("--xyz", &a.xyz)?;
    let orientation = match &a.rpy {
        Some(r) => {
            let r = parse3("--rpy", r)?;
            Some(nalgebra::UnitQuaternion::from_euler_angles(
                r[0], r[1], r[2],
            ))
        }
        None => None,
    };
    let start = match &a.start {
        Some(s) => parse_list("--start", s)?,
        None => robot
            .dof_limits()
            .iter()
            .map(|&(lo, hi)| 0.0f64.clamp(lo, hi))
            .collect(),
    };
    let target = IkTarget {
        position: nalgebra::Vector3::from(p),
        orientation,
    };
    let settings = IkSettings {
        seed: a.seed,
        ..IkSettings::default()
    };
    let sol = IkSolver::new(&robot, tip)
        .solve(&target, &start, &settings)
        .context("inverse kinematics")?;
    if a.json {
        return print_json(&json!({
            "robot": robot.name,
            "tip": robot.links[tip.0].name,
            "joint_names": robot.dof_names(),
            "q": sol.q,
            "position_error_m": sol.position_error_m,
            "orientation_error_rad": sol.orientation_error_rad,
            "attempts": sol.attempts,
        }));
    }
    println!(
        "q = {}",
        sol.q
            .iter()
            .map(|v| format!("{v:.6}"))
            .collect::<Vec<_>>()
            .join(",")
    );
    println!(
        "position error {:.2e} m, orientation error {:.2e} rad, {} attempt(s)",
        sol.position_error_m, sol.orientation_error_rad, sol.attempts
    );
    Ok(())
}
