//! Arm roles and the task region of a scene file: the loader orders a two-arm scene's arms
//! by role (whatever their order in the file), fills the touch frame in from the bases when
//! the file gives none, and refuses roles and regions that cannot hold — naming the field.

use sera_scene::{Scene, TaskRegion, ADAPTIVE, DUAL_MANIPULATOR_H_TOML, OTHER};

/// The built-in scene with its two `[[arm]]` tables swapped in the file.
fn swapped() -> String {
    let t = DUAL_MANIPULATOR_H_TOML;
    let a1 = t.find("[[arm]]\nname = \"arm_1\"").unwrap();
    let a2 = t.find("[[arm]]\nname = \"arm_2\"").unwrap();
    let end = t.find("# Table top").unwrap();
    format!("{}{}{}{}", &t[..a1], &t[a2..end], &t[a1..a2], &t[end..])
}

fn load(text: &str) -> Result<Scene, sera_scene::SceneError> {
    Scene::from_toml_str(text, "test.toml", None)
}

#[test]
fn arms_are_ordered_by_role_whatever_the_file_order() {
    let builtin = Scene::builtin("dual_manipulator_h").unwrap();
    let text = swapped();
    assert!(text.find("\"arm_2\"").unwrap() < text.find("\"arm_1\"").unwrap());
    let s = load(&text).unwrap();
    assert_eq!(s.arms[OTHER].name, "arm_1");
    assert_eq!(s.arms[ADAPTIVE].name, "arm_2");
    assert_eq!(s.bodies.len(), builtin.bodies.len());
    assert_eq!(s.pairs.len(), builtin.pairs.len());
    assert_eq!(s.task, builtin.task);
    // Without roles the file's order stands: the second arm adapts.
    let plain = text
        .replace("role = \"other\"\n", "")
        .replace("role = \"adaptive\"\n", "");
    assert_eq!(load(&plain).unwrap().arms[ADAPTIVE].name, "arm_1");
    // One role given: the other arm takes the other one.
    let one = text.replace("role = \"other\"\n", "");
    assert_eq!(load(&one).unwrap().arms[ADAPTIVE].name, "arm_2");
}

#[test]
fn the_touch_frame_defaults_to_midway_between_the_bases() {
    let s = Scene::builtin("dual_manipulator_h").unwrap();
    let r = s.task_region().unwrap();
    // Bases at x = 0 and 0.70: 0.40 × 0.60 m around (0.35, 0), 0.05–0.30 m up.
    assert_eq!(r.centre, [0.35, 0.0]);
    let (x, y, z) = r.ranges();
    assert!(
        (x[0] - 0.15).abs() < 1e-12 && (x[1] - 0.55).abs() < 1e-12,
        "{x:?}"
    );
    assert_eq!((y, z), ([-0.30, 0.30], [0.05, 0.30]));
    // Given in the file, it is what the file says.
    let moved =
        DUAL_MANIPULATOR_H_TOML.replace("[task]\n", "[task]\nregion_centre = [0.30, 0.10]\n");
    let r = load(&moved).unwrap().task_region().unwrap();
    assert_eq!(
        r,
        TaskRegion {
            centre: [0.30, 0.10],
            half: [0.20, 0.30],
            z: [0.05, 0.30]
        }
    );
}

#[test]
fn impossible_roles_and_regions_are_refused_by_field() {
    let both = DUAL_MANIPULATOR_H_TOML.replace("role = \"other\"", "role = \"adaptive\"");
    let e = load(&both).unwrap_err().to_string();
    assert!(e.contains("arm[1].role") && e.contains("Adaptive"), "{e}");
    let falling =
        DUAL_MANIPULATOR_H_TOML.replace("region_z = [0.05, 0.30]", "region_z = [0.3, 0.1]");
    let e = load(&falling).unwrap_err().to_string();
    assert!(e.contains("task") && e.contains("region_z"), "{e}");
    let unknown = DUAL_MANIPULATOR_H_TOML.replace("[task]\n", "[task]\nregion = 1\n");
    assert!(load(&unknown).unwrap_err().to_string().contains("region"));
    // A one-arm scene: no roles, no task.
    let one = "name = \"one\"\n[[arm]]\nname = \"a\"\nurdf = \"builtin:manipulator_h\"\n";
    let s = load(one).unwrap();
    assert!(s.task.is_none());
    assert!(s.task_region().unwrap_err().to_string().contains("two-arm"));
    let e = load(&format!("{one}role = \"other\"\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("arm[0].role") && e.contains("two-arm"), "{e}");
    let e = load(&format!("{one}[task]\n")).unwrap_err().to_string();
    assert!(e.contains("task") && e.contains("two-arm"), "{e}");
}
