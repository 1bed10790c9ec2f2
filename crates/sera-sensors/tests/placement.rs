//! Placement building blocks on hand-made inputs: contacts are tagged with the right face
//! and planar coordinates, the paper's site is the mean, greedy coverage picks what it
//! should and its curve is what the matrix says.

use nalgebra::Point3;
use sera_scene::Scene;
use sera_sensors::placement::{
    candidates, curve, greedy, paper_sites, tag_faces, LinkContact, PlacementSettings,
};

#[test]
fn contacts_are_tagged_with_their_face_and_the_paper_site_is_their_mean() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let robot = &scene.arms[1].robot;
    let link3 = robot.link_id("link3").unwrap();
    // Three points on link3's +x face (box frame x = +half extent), given in the box frame
    // and moved into the link frame.
    let faces = tag_faces(&scene, 1, &[]);
    let plus_x = faces
        .iter()
        .find(|f| f.face.link == link3 && f.face.axis == 0 && f.face.positive)
        .unwrap();
    let hx = plus_x.face.half_extents.x;
    let pts_box = [(0.01, 0.02), (-0.03, 0.04), (0.05, -0.03)];
    let contacts: Vec<LinkContact> = pts_box
        .iter()
        .map(|&(y, z)| LinkContact {
            link: link3,
            point_in_link: plus_x.face.link_from_box * Point3::new(hx, y, z),
        })
        .collect();
    let tagged = tag_faces(&scene, 1, &contacts);
    let f = tagged
        .iter()
        .find(|f| f.face.link == link3 && f.face.axis == 0 && f.face.positive)
        .unwrap();
    assert_eq!(f.uv.len(), 3);
    for ((u, v), (y, z)) in f.uv.iter().zip(pts_box) {
        assert!((u - y).abs() < 1e-12 && (v - z).abs() < 1e-12); // u = box y, v = box z for an x face
    }
    assert_eq!(tagged.iter().map(|f| f.uv.len()).sum::<usize>(), 3);
    let sites = paper_sites(&scene, 1, &tagged, 3);
    // 3 longest links x 4 long faces.
    assert_eq!(sites.len(), 12);
    let names: std::collections::BTreeSet<String> = sites
        .iter()
        .map(|(s, _)| robot.links[s.link.0].name.clone())
        .collect();
    assert_eq!(
        names.into_iter().collect::<Vec<_>>(),
        ["link3", "link4", "link6"]
    );
    let (site, n) = &sites[0];
    assert_eq!(*n, 3);
    let mean = site.link_from_sensor.translation.vector;
    let expected = plus_x.face.link_from_box * Point3::new(hx, 0.01, 0.01); // the means of y and z
    assert!((mean - expected.coords).norm() < 1e-12);
    // Its boresight is the face normal.
    let axis = site.link_from_sensor.rotation * nalgebra::Vector3::x();
    assert!((axis - plus_x.face.normal_in_link()).norm() < 1e-12);
}

#[test]
fn greedy_covers_the_most_new_events_first() {
    // 4 candidates x 6 events: c0 covers {0,1,2}, c1 {3,4}, c2 {2,3,4,5}, c3 {5}.
    let m = |set: &[usize]| (0..6).map(|e| set.contains(&e)).collect::<Vec<bool>>();
    let detected = vec![m(&[0, 1, 2]), m(&[3, 4]), m(&[2, 3, 4, 5]), m(&[5])];
    let (chosen, c) = greedy(&detected, 1.0, 10);
    assert_eq!(chosen, vec![2, 0]);
    assert_eq!(c, vec![4.0 / 6.0, 1.0]);
    // Target share and the sensor cap stop it.
    assert_eq!(greedy(&detected, 0.5, 10).0, vec![2]);
    assert_eq!(greedy(&detected, 1.0, 1).0, vec![2]);
    assert_eq!(
        curve(&detected, &[1, 3, 0]),
        vec![2.0 / 6.0, 3.0 / 6.0, 1.0]
    );
}

#[test]
fn candidates_cover_every_face_with_a_grid_and_tilts() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let s = PlacementSettings::default();
    let c = candidates(&scene, 1, &s);
    assert_eq!(c.len(), 7 * 6 * s.grid * s.grid * 5);
    // Every candidate sits on its link's box surface and looks outward.
    for site in c.iter().step_by(37) {
        let body = scene
            .bodies
            .iter()
            .find(
                |b| matches!(b.owner, sera_scene::Owner::Arm { arm: 1, link } if link == site.link),
            )
            .unwrap();
        let p = body
            .frame_from_shape
            .inverse_transform_point(&Point3::from(site.link_from_sensor.translation.vector));
        let h = body.cuboid.unwrap().half_extents;
        let r = p.coords.component_div(&h).abs().max();
        assert!((r - 1.0).abs() < 1e-9, "{} not on the surface", site.name);
        let axis = body.frame_from_shape.rotation.inverse()
            * (site.link_from_sensor.rotation * nalgebra::Vector3::x());
        assert!(
            axis.dot(&p.coords.component_div(&h)) > 0.0,
            "{} looks inward",
            site.name
        );
    }
}

#[test]
fn site_records_round_trip() {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    for site in candidates(&scene, 1, &PlacementSettings::default())
        .iter()
        .step_by(101)
    {
        let rec = site.record(&scene);
        let json = serde_json::to_string(&rec).unwrap();
        let back =
            sera_sensors::SensorSite::from_record(&scene, &serde_json::from_str(&json).unwrap())
                .unwrap();
        assert_eq!(back.link, site.link);
        assert!(
            (back.link_from_sensor.translation.vector - site.link_from_sensor.translation.vector)
                .norm()
                < 1e-15
        );
        assert!(
            back.link_from_sensor
                .rotation
                .angle_to(&site.link_from_sensor.rotation)
                < 1e-12
        );
    }
    let mut bad = candidates(&scene, 1, &PlacementSettings::default())[0].record(&scene);
    bad.link = "link9".into();
    assert!(sera_sensors::SensorSite::from_record(&scene, &bad)
        .unwrap_err()
        .to_string()
        .contains("link9"));
}

/// `sensors.json` through its typed reader and writer: a written file reads back equal; a
/// file holding only `sensors` is enough; a bad file is refused naming the file and line,
/// an unknown arm naming the sensor and the arms there are, an empty list as such.
#[test]
fn sensors_files_round_trip_and_bad_ones_are_named() {
    use sera_sensors::{SensorError, SensorsFile};
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let dir = std::env::temp_dir().join(format!("sera-sensors-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sites = candidates(&scene, 1, &PlacementSettings::default());
    let file = SensorsFile {
        data: "d".into(),
        events: [3, 1],
        sensors: sites.iter().step_by(50).map(|s| s.record(&scene)).collect(),
        ..SensorsFile::default()
    };
    let p = dir.join("sensors.json");
    file.write(&p).unwrap();
    assert!(!dir.join("sensors.json.tmp").exists());
    let back = SensorsFile::read(&p).unwrap();
    // serde_json parses floats to within an ulp, not always to the same bits.
    assert_eq!((back.data.as_str(), back.events), ("d", [3, 1]));
    assert_eq!(back.sensors.len(), file.sensors.len());
    for (a, b) in back.sensors.iter().zip(&file.sensors) {
        assert_eq!((&a.name, &a.arm, &a.link), (&b.name, &b.arm, &b.link));
        let close = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-15);
        assert!(
            close(&a.xyz, &b.xyz) && close(&a.xyzw, &b.xyzw),
            "{a:?} vs {b:?}"
        );
    }
    assert_eq!(back.sites(&scene).unwrap().len(), file.sensors.len());
    // Only the sensors.
    let only = serde_json::json!({ "sensors": file.sensors });
    std::fs::write(&p, only.to_string()).unwrap();
    assert_eq!(SensorsFile::read(&p).unwrap().sensors, back.sensors);
    // Broken JSON: the file and the line.
    std::fs::write(&p, "{\n  \"sensors\": [\n  oops\n]}").unwrap();
    let e = SensorsFile::read(&p).unwrap_err();
    assert!(matches!(e, SensorError::Json { .. }), "{e}");
    assert!(
        e.to_string().contains("sensors.json") && e.to_string().contains("line 3"),
        "{e}"
    );
    // An arm the scene does not have.
    let mut wrong = file.clone();
    wrong.sensors[0].arm = "arm_9".into();
    let e = wrong.sites(&scene).unwrap_err().to_string();
    assert!(e.contains("arm_9") && e.contains("arm_1, arm_2"), "{e}");
    // No sensor.
    std::fs::write(&p, r#"{"sensors": []}"#).unwrap();
    assert!(matches!(
        SensorsFile::read(&p),
        Err(SensorError::NoSensors { .. })
    ));
    let _ = std::fs::remove_dir_all(&dir);
}
