//! The probe scene the sensor tests measure against: a 0.1 m cube on an x slider (centre
//! at x = q, z = 0.5), its +x face at x = q + 0.05, and a sensor at that face's centre.

use std::path::PathBuf;

use sera_scene::Scene;
use sera_sensors::{link_faces, SensorSite};

/// The probe arm and `boxes` (extra `[[box]]` entries).
pub fn scene(boxes: &str) -> Scene {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let text =
        format!("name = \"probe\"\n[[arm]]\nname = \"probe\"\nurdf = \"slider_box.urdf\"\n{boxes}");
    Scene::from_toml_str(&text, "probe", Some(&dir)).unwrap()
}

/// A sensor at the centre of the probe's +x face, looking along +x.
pub fn front_sensor(scene: &Scene) -> SensorSite {
    let face = link_faces(scene, 0)
        .into_iter()
        .find(|f| f.axis == 0 && f.positive)
        .unwrap();
    SensorSite {
        name: face.name(scene),
        arm: 0,
        link: face.link,
        link_from_sensor: face.site(0.0, 0.0, 0.0, 0.0),
    }
}
