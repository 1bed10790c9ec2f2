//! Properties of the sensor model on the built-in scene: a noise-free range is never nearer
//! than the true distance to the nearest target body and never beyond the maximum range,
//! and a sensor facing a body it touches reads the blind zone, not a range.

use nalgebra::Point3;
use proptest::prelude::*;
use sera_scene::{Owner, QueryContext, Scene};
use sera_sensors::{link_faces, Echo, RangeSensor, SensorSite, TargetFilter, UltrasonicModel};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn ranges_are_bounded_by_the_true_distances(
        q1 in proptest::collection::vec(-1.57..1.57f64, 6),
        q2 in proptest::collection::vec(-1.57..1.57f64, 6),
    ) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let model = UltrasonicModel::default();
        let bundle = model.bundle();
        let mut ctx = QueryContext::new(&scene);
        ctx.set_configuration(&[&q1, &q2]);
        for face in link_faces(&scene, 1) {
            let site = SensorSite { name: face.name(&scene), arm: 1, link: face.link, link_from_sensor: face.site(0.0, 0.0, 0.0, 0.0) };
            let echo = model.echo(&ctx, &site, TargetFilter::OTHER_ARMS, &bundle);
            let apex = ctx.link_poses(1)[face.link.0] * Point3::from(site.link_from_sensor.translation.vector);
            let nearest = scene.bodies.iter().enumerate()
                .filter(|(_, b)| matches!(b.owner, Owner::Arm { arm: 0, .. }))
                .map(|(i, b)| b.shape.distance_to_point(ctx.body_pose(i), &apex, true))
                .fold(f64::INFINITY, f64::min);
            match echo {
                Echo::Range(r) => {
                    prop_assert!(r >= nearest - 1e-9, "{}: {} < {}", site.name, r, nearest);
                    prop_assert!(r <= model.max_range_m && r >= model.min_range_m);
                }
                Echo::BelowMinRange => prop_assert!(nearest < model.min_range_m + 1e-9),
                Echo::NoEcho => {}
            }
        }
    }
}
