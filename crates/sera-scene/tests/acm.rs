//! The allowed-collision matrix: computed like MoveIt's setup assistant, read back from
//! `acm.toml` and from an SRDF, with errors naming the file and the entry.

use std::path::PathBuf;

use parry3d_f64::query;
use rand::SeedableRng;
use sera_scene::acm::{AcmReason, AcmSettings};
use sera_scene::{compute_acm, QueryContext, Scene};

fn scenes_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes")
}

fn ur5_without_acm() -> Scene {
    Scene::load_without_acm(scenes_dir().join("dual_ur5.toml").to_str().unwrap()).unwrap()
}

#[test]
fn computed_matrix_follows_the_rules_and_is_seeded() {
    let scene = ur5_without_acm();
    let settings = AcmSettings {
        samples: 2000,
        seed: 4,
        always_fraction: 0.95,
    };
    let report = compute_acm(&scene, &settings).unwrap();
    assert_eq!(report.file.samples, 2000);
    assert_eq!(
        compute_acm(&scene, &settings).unwrap(),
        report,
        "same seed, same matrix"
    );
    for p in &report.file.pairs {
        match p.reason {
            AcmReason::Never => assert_eq!(p.colliding, 0, "{p:?}"),
            AcmReason::Always => assert!(p.colliding >= 1900 && p.b != "table", "{p:?}"),
            AcmReason::Default => assert!(p.b != "table", "{p:?}"),
            AcmReason::Adjacent => {
                let (arm, a) = p.a.split_once('/').unwrap();
                let (_, b) = p.b.split_once('/').unwrap();
                let robot = &scene.arms.iter().find(|x| x.name == arm).unwrap().robot;
                assert!(robot.adjacent(robot.link_id(a).unwrap(), robot.link_id(b).unwrap()));
            }
        }
        // Never an arm–arm pair.
        let arm_of = |s: &str| s.split_once('/').map(|(a, _)| a.to_owned());
        if let (Some(x), Some(y)) = (arm_of(&p.a), arm_of(&p.b)) {
            assert_eq!(x, y, "{p:?}");
        }
    }
    for c in &report.checked {
        assert!(c.colliding > 0 && c.colliding < 1900, "{c:?}");
    }
    // UR5: 6 adjacent pairs per arm; wrist_1 and wrist_3 (wrist_2 between) never meet.
    let adjacent = report
        .file
        .pairs
        .iter()
        .filter(|p| p.reason == AcmReason::Adjacent)
        .count();
    assert_eq!(adjacent, 12);
    assert!(report.file.pairs.iter().any(|p| p.a == "arm_1/wrist_1_link"
        && p.b == "arm_1/wrist_3_link"
        && p.reason == AcmReason::Never));
    assert!(report.colliding_share_after <= report.colliding_share_before);
    assert!(compute_acm(
        &scene,
        &AcmSettings {
            samples: 0,
            ..settings
        }
    )
    .is_err());
}

/// The shipped matrix's `never` pairs stay apart on fresh samples (another seed), checked
/// with parry's own queries.
#[test]
fn shipped_never_pairs_do_not_touch_on_fresh_samples() {
    let with = Scene::load(scenes_dir().join("dual_ur5.toml").to_str().unwrap()).unwrap();
    let without = ur5_without_acm();
    let never: Vec<_> = with
        .excluded
        .iter()
        .filter(|(_, _, why)| *why == "never")
        .map(|(a, b, _)| (a.to_string(), b.to_string()))
        .collect();
    assert!(!never.is_empty());
    assert!(with.pairs.len() < without.pairs.len());
    let mut ctx = QueryContext::new(&without);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    for _ in 0..2000 {
        let q1 = without.arms[0].robot.random_configuration(&mut rng);
        let q2 = without.arms[1].robot.random_configuration(&mut rng);
        ctx.set_configuration(&[&q1, &q2]);
        for p in &without.pairs {
            let (a, b) = (&without.bodies[p.a], &without.bodies[p.b]);
            let name = (
                without.owner_ref(a.owner).to_string(),
                without.owner_ref(b.owner).to_string(),
            );
            if never.contains(&name) {
                let hit = query::intersection_test(
                    ctx.body_pose(p.a),
                    &*a.shape,
                    ctx.body_pose(p.b),
                    &*b.shape,
                )
                .unwrap();
                assert!(!hit, "{name:?} touches at {q1:?} {q2:?}");
            }
        }
    }
}

fn scene_with(collision_extra: &str, arm_extra: &str) -> String {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/ur5/ur5.urdf");
    format!(
        "name = \"t\"\n[[arm]]\nname = \"arm_1\"\nurdf = \"{}\"\n{arm_extra}\n[[box]]\nname = \"table\"\nsize = [1.0, 1.0, 0.05]\nxyz = [0.0, 0.0, -0.025]\n[collision]\n{collision_extra}\n",
        urdf.display()
    )
}

#[test]
fn acm_and_srdf_files_are_read_and_bad_entries_named() {
    let dir = std::env::temp_dir().join(format!("sera-acm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plain = Scene::from_toml_str(&scene_with("", ""), "t", Some(&dir)).unwrap();
    let report = compute_acm(
        &plain,
        &AcmSettings {
            samples: 500,
            ..AcmSettings::default()
        },
    )
    .unwrap();
    std::fs::write(dir.join("acm.toml"), report.file.to_toml()).unwrap();
    let with =
        Scene::from_toml_str(&scene_with("acm = \"acm.toml\"", ""), "t", Some(&dir)).unwrap();
    for p in report
        .file
        .pairs
        .iter()
        .filter(|p| p.reason != AcmReason::Adjacent)
    {
        assert!(
            with.excluded.iter().any(|(a, b, why)| {
                a.to_string() == p.a && b.to_string() == p.b && *why == p.reason.as_str()
            }),
            "{p:?} not excluded"
        );
    }
    assert!(with.pairs.len() < plain.pairs.len());

    // An SRDF entry disables its pair, by the arm's own link names.
    std::fs::write(
        dir.join("r.srdf"),
        r#"<robot name="ur5"><disable_collisions link1="upper_arm_link" link2="wrist_2_link" reason="User"/></robot>"#,
    )
    .unwrap();
    let srdf = Scene::from_toml_str(&scene_with("", "srdf = \"r.srdf\""), "t", Some(&dir)).unwrap();
    assert!(srdf.excluded.iter().any(|(a, b, why)| {
        a.to_string() == "arm_1/upper_arm_link"
            && b.to_string() == "arm_1/wrist_2_link"
            && *why == "srdf"
    }));

    // Bad entries: unknown link, missing attribute, a missing file.
    std::fs::write(
        dir.join("bad.srdf"),
        r#"<robot><disable_collisions link1="elbow" link2="wrist_2_link"/></robot>"#,
    )
    .unwrap();
    let e = Scene::from_toml_str(&scene_with("", "srdf = \"bad.srdf\""), "t", Some(&dir))
        .unwrap_err()
        .to_string();
    assert!(e.contains("arm_1/elbow") && e.contains("srdf"), "{e}");
    std::fs::write(
        dir.join("bad2.srdf"),
        r#"<robot><disable_collisions link1="x"/></robot>"#,
    )
    .unwrap();
    let e = Scene::from_toml_str(&scene_with("", "srdf = \"bad2.srdf\""), "t", Some(&dir))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad2.srdf") && e.contains("link2"), "{e}");
    std::fs::write(
        dir.join("bad.toml"),
        "scene = \"t\"\nsamples = 1\nseed = 0\nalways_fraction = 0.95\n[[disable]]\na = \"arm_1/nope\"\nb = \"table\"\nreason = \"never\"\n",
    )
    .unwrap();
    let e = Scene::from_toml_str(&scene_with("acm = \"bad.toml\"", ""), "t", Some(&dir))
        .unwrap_err()
        .to_string();
    assert!(e.contains("arm_1/nope") && e.contains("acm"), "{e}");
    let e = Scene::from_toml_str(&scene_with("acm = \"missing.toml\"", ""), "t", Some(&dir))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.toml"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `AcmFile::to_srdf` round trip: the written SRDF, read back with `read_srdf_disabled`,
/// names exactly the matrix's self pairs of that arm (and no table pair); a scene that loads
/// it instead of the ACM checks the same pairs.
#[test]
fn the_matrix_written_as_an_srdf_reads_back_as_the_same_self_pairs() {
    let dir = std::env::temp_dir().join(format!("sera-srdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plain = Scene::from_toml_str(&scene_with("", ""), "t", Some(&dir)).unwrap();
    let mut report = compute_acm(
        &plain,
        &AcmSettings {
            samples: 500,
            ..AcmSettings::default()
        },
    )
    .unwrap();
    // A link name XML must escape survives the trip.
    report.file.pairs.push(sera_scene::acm::AcmPair {
        a: "arm_1/a&<b>\"c'".into(),
        b: "arm_1/d".into(),
        reason: AcmReason::Never,
        colliding: 0,
    });
    let text = report.file.to_srdf("arm_1", "ur5");
    let path = dir.join("arm_1.srdf");
    std::fs::write(&path, &text).unwrap();
    let read = sera_scene::acm::read_srdf_disabled(&path).unwrap();
    let mut want: Vec<(String, String)> = report
        .file
        .pairs
        .iter()
        .filter_map(|p| {
            Some((
                p.a.strip_prefix("arm_1/")?.to_owned(),
                p.b.strip_prefix("arm_1/")?.to_owned(),
            ))
        })
        .collect();
    assert!(want.len() >= 5, "{want:?}");
    assert!(
        report.file.pairs.iter().any(|p| p.b == "table"),
        "a table pair to leave out"
    );
    let mut got = read.clone();
    want.sort();
    got.sort();
    assert_eq!(got, want);
    assert!(text.contains(r#"reason="Adjacent""#) && text.contains(r#"<robot name="ur5">"#));

    // Loaded as the arm's SRDF (the hand-made pair removed), it disables the same self pairs.
    report.file.pairs.pop();
    std::fs::write(&path, report.file.to_srdf("arm_1", "ur5")).unwrap();
    let via_srdf =
        Scene::from_toml_str(&scene_with("", "srdf = \"arm_1.srdf\""), "t", Some(&dir)).unwrap();
    let self_pairs = |s: &Scene| {
        let mut v: Vec<(String, String)> = s
            .pairs
            .iter()
            .map(|p| {
                (
                    s.owner_ref(s.bodies[p.a].owner).to_string(),
                    s.owner_ref(s.bodies[p.b].owner).to_string(),
                )
            })
            .filter(|(_, b)| b != "table")
            .collect();
        v.sort();
        v
    };
    std::fs::write(dir.join("acm.toml"), report.file.to_toml()).unwrap();
    let via_acm =
        Scene::from_toml_str(&scene_with("acm = \"acm.toml\"", ""), "t", Some(&dir)).unwrap();
    assert_eq!(self_pairs(&via_srdf), self_pairs(&via_acm));
    assert!(self_pairs(&via_srdf).len() < self_pairs(&plain).len());
}
