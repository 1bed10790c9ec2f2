//! Properties of the sensor model on the built-in scene: a noise-free range is never nearer
//! than the true distance to the nearest target body and never beyond the maximum range,
//! and a sensor facing a body it touches reads the blind zone, not a range; and the cone's
//! answer is its definition's, every ray of the bundle cast (the rays it skips miss).

use nalgebra::{Point3, Vector3};
use parry3d_f64::query::Ray;
use proptest::prelude::*;
use sera_scene::{Owner, QueryContext, Scene};
use sera_sensors::{
    face_centre_sites, link_faces, multizone, Echo, RangeSensor, SensorSite, TargetFilter,
    UltrasonicModel,
};

/// The cone's answer by its definition, nothing culled: per body of arm_1, the blind zone
/// when the apex is inside it, its exact nearest point when that lies in the cone, else the
/// nearest hit of any ray of the bundle; the nearest over the bodies.
fn brute_echo(
    ctx: &QueryContext,
    site: &SensorSite,
    model: &dyn RangeSensor,
    bundle: &[Vector3<f64>],
) -> Echo {
    let scene = ctx.scene();
    let pose = ctx.link_poses(site.arm)[site.link.0] * site.link_from_sensor;
    let apex = Point3::from(pose.translation.vector);
    let axis = pose.rotation * Vector3::x();
    let mut best = f64::INFINITY;
    for (i, b) in scene.bodies.iter().enumerate() {
        if !matches!(b.owner, Owner::Arm { arm: 0, .. }) {
            continue;
        }
        let proj = b.shape.project_point(ctx.body_pose(i), &apex, true);
        if proj.is_inside {
            return Echo::BelowMinRange;
        }
        let to_p = proj.point - apex;
        let d = to_p.norm();
        if d > 0.0 && to_p.dot(&axis) >= d * model.half_angle_rad().cos() {
            best = best.min(d);
            continue;
        }
        for dir in bundle {
            let ray = Ray::new(apex, pose.rotation * dir);
            if let Some(t) = b
                .shape
                .cast_ray(ctx.body_pose(i), &ray, model.max_range_m(), true)
            {
                best = best.min(t);
            }
        }
    }
    if best < model.min_range_m() {
        Echo::BelowMinRange
    } else if best <= model.max_range_m() {
        Echo::Range(best)
    } else {
        Echo::NoEcho
    }
}

/// `a` and `b` are the same answer (ranges within rounding).
fn same_echo(a: Echo, b: Echo) -> bool {
    match (a, b) {
        (Echo::Range(x), Echo::Range(y)) => (x - y).abs() <= 1e-12,
        _ => a == b,
    }
}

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

    /// The ultrasonic cones of the 42 faces and the 672 zones of 4 × 4 multi-zone packages
    /// on them answer as the definition does (`brute_echo`).
    #[test]
    fn the_cone_answers_as_its_definition_with_every_ray_cast(
        q1 in proptest::collection::vec(-1.57..1.57f64, 6),
        q2 in proptest::collection::vec(-1.57..1.57f64, 6),
    ) {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let mut ctx = QueryContext::new(&scene);
        ctx.set_configuration(&[&q1, &q2]);
        let faces = face_centre_sites(&scene, 1);
        let ultrasonic = UltrasonicModel::default();
        let zone = multizone::zone_model(4);
        let suites: [(&dyn RangeSensor, Vec<SensorSite>); 2] =
            [(&ultrasonic, faces.clone()), (&zone, multizone::zone_sites(&faces, 4))];
        let mut heard = 0;
        for (model, sites) in suites {
            let bundle = model.bundle();
            for site in &sites {
                let fast = model.echo(&ctx, site, TargetFilter::OTHER_ARMS, &bundle);
                let brute = brute_echo(&ctx, site, model, &bundle);
                prop_assert!(same_echo(fast, brute), "{}: {:?} against {:?}", site.name, fast, brute);
                heard += usize::from(fast != Echo::NoEcho);
            }
        }
        // The zones reach 4 m: some of them hear arm_1 in every drawn case.
        prop_assert!(heard > 0);
    }
}
