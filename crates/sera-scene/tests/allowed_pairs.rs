//! Evidence for the built-in scene's allowed-collision entries: link1 and link3 of a
//! Manipulator-H never touch when the links are the convex hulls of ROBOTIS' own meshes
//! (a hull contains its mesh, so this also holds for the meshes), while their cuboids
//! do in a large share of configurations. Reads `shared/robots` beside the repository.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sera_scene::{PairMask, QueryContext, Scene};

#[test]
fn builtin_allowed_pairs_never_touch_with_meshes() {
    let urdf = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/robots/manipulator_h/manipulator_h.urdf");
    assert!(
        urdf.is_file(),
        "reference robot not found at {}",
        urdf.display()
    );
    let mesh_scene = format!(
        "name = \"mesh\"\n[[arm]]\nname = \"arm_1\"\nurdf = \"{}\"\n[collision]\nmesh_mode = \"convex_hull\"\n",
        urdf.display()
    );
    let meshes = Scene::from_toml_str(&mesh_scene, "mesh", None).unwrap();
    let boxes = Scene::from_toml_str(
        "name = \"boxes\"\n[[arm]]\nname = \"arm_1\"\nurdf = \"builtin:manipulator_h\"\n",
        "boxes",
        None,
    )
    .unwrap();
    let (mut cm, mut cb) = (QueryContext::new(&meshes), QueryContext::new(&boxes));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let limits = boxes.arms[0].robot.dof_limits();
    let (mut mesh_hits, mut box_hits) = (0, 0);
    let n = 3000;
    for _ in 0..n {
        let q: Vec<f64> = limits
            .iter()
            .map(|&(lo, hi)| rng.random_range(lo..hi))
            .collect();
        let is_pair = |(a, b, _): &(sera_scene::LinkRef, sera_scene::LinkRef, _)| {
            (a.name == "link1" && b.name == "link3") || (a.name == "link3" && b.name == "link1")
        };
        mesh_hits += cm
            .colliding_pairs(&[&q], PairMask::ALL)
            .iter()
            .filter(|p| is_pair(p))
            .count();
        box_hits += cb
            .colliding_pairs(&[&q], PairMask::ALL)
            .iter()
            .filter(|p| is_pair(p))
            .count();
    }
    println!("link1-link3: {mesh_hits}/{n} with mesh hulls, {box_hits}/{n} with cuboids");
    assert_eq!(mesh_hits, 0);
    assert!(
        box_hits > n / 5,
        "the cuboid artefact this entry exists for: {box_hits}"
    );
}
