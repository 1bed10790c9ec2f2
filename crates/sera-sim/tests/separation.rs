//! The speed-and-separation formula (ISO/TS 15066 style) against its definition.

use proptest::prelude::*;
use sera_sensors::UltrasonicModel;
use sera_sim::Separation;

proptest! {
    #[test]
    fn the_allowed_speed_is_the_largest_that_keeps_the_separation(
        d in 0.0f64..1.0,
        k in 0.05f64..1.5,
        r in 0.02f64..2.0,
        v_h in 0.0f64..1.5,
    ) {
        let s = Separation::default();
        let m = UltrasonicModel::default();
        let v = s.allowed_speed(&m, d, k, r, v_h);
        let s0 = s.safety_distance(&m, 0.0, k, r, v_h);
        if d < s0 {
            // Even standing still is too close: a protective stop.
            prop_assert!(v < 0.0);
        } else {
            prop_assert!(v >= 0.0);
            // S(v) = d at the allowed speed, and S grows with speed.
            let at = s.safety_distance(&m, v, k, r, v_h);
            prop_assert!((at - d).abs() < 1e-9 * (1.0 + d), "S({v}) = {at} vs d = {d}");
            prop_assert!(s.safety_distance(&m, v * 1.01 + 1e-9, k, r, v_h) > d);
        }
    }

    #[test]
    fn the_safety_distance_adds_up_as_documented(
        v_r in 0.0f64..1.5,
        k in 0.05f64..1.5,
        r in 0.02f64..2.0,
        v_h in 0.0f64..1.5,
    ) {
        let s = Separation::default();
        let m = UltrasonicModel::default();
        let t_r = m.period_s + s.control_dt_s;
        let t_s = v_r / k / s.joint_accel;
        let z_d = 3.0 * m.noise_sigma_m + r * (m.fov_deg.to_radians() / 2.0).tan();
        let expect = v_h * (t_r + t_s) + v_r * t_r + v_r * t_s / 2.0 + z_d + s.margin_m;
        prop_assert!((s.safety_distance(&m, v_r, k, r, v_h) - expect).abs() < 1e-12);
    }
}

/// Every remembered point lies on arm_1 within its stated uncertainty `Z_d = 3σ + r tan(half
/// cone angle)`: echoes of the table and of arm_2 itself are explained away, the rest is the
/// other arm.
#[test]
fn sensed_points_lie_on_arm_1_within_their_uncertainty() {
    use rand::SeedableRng;
    use sera_scene::{Owner, PairMask, QueryContext, Scene};
    use sera_sensors::{face_centre_sites, Reading, SensorArray};
    use sera_sim::perception::Perception;
    use sera_sim::Observation;
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let model = UltrasonicModel::default();
    let sensor: sera_sensors::Sensor = std::sync::Arc::new(model.clone());
    let sites = face_centre_sites(&scene, 1);
    let s = Separation::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let mut ctx = QueryContext::new(&scene);
    let (mut seen, mut configs) = (0, 0);
    while configs < 40 {
        let q1 = scene.arms[0].robot.random_configuration(&mut rng);
        let q2 = scene.arms[1].robot.random_configuration(&mut rng);
        if ctx.in_collision_with(&[&q1, &q2], PairMask::ALL) {
            continue;
        }
        configs += 1;
        let mut array = SensorArray::new(sites.clone(), sensor.clone(), configs);
        let mut readings: Vec<Reading> = Vec::new();
        ctx.set_configuration(&[&q1, &q2]);
        array.poll(0.0, &ctx, &mut readings);
        let mut p = Perception::new(&scene, 1, sites.clone(), sensor.clone()).unwrap();
        p.sense(
            &Observation {
                t: 0.0,
                q: &q2,
                target: &q2,
                target_index: 0,
                readings: &readings,
                joint_states: &[],
            },
            &s,
        );
        ctx.set_configuration(&[&q1, &q2]);
        for o in p.memory() {
            let d = scene
                .bodies
                .iter()
                .enumerate()
                .filter(|(_, b)| matches!(b.owner, Owner::Arm { arm: 0, .. }))
                .filter_map(|(i, b)| {
                    let c = b.cuboid?;
                    let local = ctx.body_pose(i).inverse_transform_point(&o.p);
                    // Distance to the box surface (inside counts as its depth).
                    let out = (local.coords.abs() - c.half_extents)
                        .map(|x| x.max(0.0))
                        .norm();
                    let depth = (c.half_extents - local.coords.abs()).min().max(0.0);
                    Some(out.max(depth))
                })
                .fold(f64::INFINITY, f64::min);
            let z_d = 3.0 * model.noise_sigma_m + o.range * model.half_angle_rad().tan();
            assert!(
                d <= z_d + 1e-3,
                "point {:?} is {d} m from arm_1 (Z_d {z_d})",
                o.p
            );
            seen += 1;
        }
    }
    assert!(seen > 20, "only {seen} points in 40 configurations");
}

/// The directed separation (feature `directional`) is conservative: at the speed it allows,
/// along the braking motion it assumes (on for `T_r`, then braking at `joint_accel` to rest,
/// sampled every 0.2 mrad here), the true obstacle — anywhere within `Z_d` of where it was
/// seen and coming straight at the arm at `v_h` — stays at least `C` from arm_2's links.
mod directed {
    use super::*;
    use nalgebra::{Point3, Vector3};
    use sera_scene::{QueryContext, Scene};
    use sera_sensors::face_centre_sites;
    use sera_sim::perception::{Obstacle, Perception};
    use std::sync::OnceLock;

    fn perception() -> &'static (Scene, Perception) {
        static P: OnceLock<(Scene, Perception)> = OnceLock::new();
        P.get_or_init(|| {
            let scene = Scene::builtin("dual_manipulator_h").unwrap();
            let sites = face_centre_sites(&scene, 1);
            let p = Perception::new(
                &scene,
                1,
                sites,
                std::sync::Arc::new(UltrasonicModel::default()),
            )
            .unwrap();
            (scene, p)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        #[test]
        fn the_allowed_speed_keeps_the_true_separation(
            q in prop::collection::vec(-1.5f64..1.5, 6),
            dir in prop::collection::vec(-1.0f64..1.0, 6),
            offset in prop::array::uniform3(-0.6f64..0.6),
            range in 0.05f64..1.0,
            v_h in 0.0f64..1.0,
        ) {
            let (_, base) = perception();
            let s = Separation { directional: true, ..Separation::default() };
            let model = base.model().clone();
            let known = base.known();
            let mut ctx = QueryContext::new(&known);
            // A point somewhere near arm_2's wrist, far enough that standing still is safe.
            ctx.set_configuration(&[&q]);
            let wrist = ctx.link_poses(0).last().unwrap().translation.vector;
            let p = Point3::from(wrist + Vector3::from(offset));
            let mut per = Perception::new(&perception().0, 1, face_centre_sites(&perception().0, 1), model.clone()).unwrap();
            per.remember([Obstacle { p, seen: 0.0, range, v_h }]);
            let current = per.distances(&mut ctx, &q);
            let t_r = s.reaction_s(&*model);
            let z_d = s.uncertainty(&*model, range);
            let t_max = t_r + s.joint_speed / s.joint_accel;
            prop_assume!(current[0] > v_h * t_max + z_d + s.margin_m + 0.05);
            let m = dir.iter().map(|x| x.abs()).fold(0.0, f64::max);
            prop_assume!(m > 0.1);
            let target: Vec<f64> = q.iter().zip(&dir).map(|(a, d)| a + d).collect();
            let g = per.govern(&s, &mut ctx, &q, &target, &current, 0.0);
            prop_assert!(!g.stopped, "standing still is safe here, moving slowly too");
            let omega = g.scale * s.joint_speed;
            let u: Vec<f64> = dir.iter().map(|d| d / m).collect();
            let t_s = omega / s.joint_accel;
            // Fine replay of the braking motion.
            let steps = 4000;
            let t_end = t_r + t_s;
            let mut qs = q.clone();
            for i in 0..=steps {
                let tau = t_end * i as f64 / steps as f64;
                let theta = if tau <= t_r {
                    omega * tau
                } else {
                    let x = tau - t_r;
                    omega * t_r + omega * x - s.joint_accel * x * x / 2.0
                };
                for (x, (a, d)) in qs.iter_mut().zip(q.iter().zip(&u)) {
                    *x = a + d * theta;
                }
                let d = per.distances(&mut ctx, &qs)[0];
                let true_sep = d - z_d - v_h * tau;
                prop_assert!(
                    true_sep >= s.margin_m - 1e-9,
                    "at τ = {tau:.3} s (scale {:.3}) the true separation is {true_sep:.4} m",
                    g.scale
                );
            }
        }
    }

    /// Wedged: nearer a standing point than its separation distance (a far look's
    /// uncertainty), a second point where a full-speed braking motion away from the first
    /// would come too near it and a quarter-speed one would not. Before, nothing moved the
    /// arm (every way out came nearer a point within reach); now it moves away from the
    /// first at a speed the second allows. Were the first approaching, it stands (standing,
    /// arm_2 is not at fault).
    #[test]
    fn a_wedged_arm_may_move_away_from_the_standing_points_it_violates() {
        let (_, base) = perception();
        let s = Separation {
            directional: true,
            ..Separation::default()
        };
        let model = base.model().clone();
        let known = base.known();
        let mut ctx = QueryContext::new(&known);
        let need = |range: f64| s.uncertainty(&*model, range) + s.margin_m;
        let t_r = s.reaction_s(&*model);
        let braking = |w: f64| w * t_r + w * w / (2.0 * s.joint_accel);
        let with = |p1: Point3<f64>, v_h: f64, p2: Point3<f64>| {
            let mut per = Perception::new(
                &perception().0,
                1,
                face_centre_sites(&perception().0, 1),
                model.clone(),
            )
            .unwrap();
            per.remember([
                // Seen 1 m away: Z_d = 9 mm + 1 m · tan 7.5° ≈ 14 cm.
                Obstacle {
                    p: p1,
                    seen: 0.0,
                    range: 1.0,
                    v_h,
                },
                Obstacle {
                    p: p2,
                    seen: 0.0,
                    range: 0.05,
                    v_h: 0.0,
                },
            ]);
            per
        };
        let mut found = 0;
        for q in [
            [0.0, 0.3, -0.4, 0.0, 0.5, 0.0],
            [0.4, -0.2, 0.6, 0.3, -0.4, 0.2],
        ] {
            ctx.set_configuration(&[&q]);
            let wrist = ctx.link_poses(0).last().unwrap().translation.vector;
            for e in [
                Vector3::x(),
                -Vector3::x(),
                Vector3::y(),
                -Vector3::y(),
                Vector3::z(),
            ] {
                let p1 = Point3::from(wrist + e * 0.12);
                let first_only = with(p1, 0.0, p1);
                let d1 = first_only.distances(&mut ctx, &q)[0];
                if !(d1 > 0.01 && d1 < need(1.0) - 0.01) {
                    continue;
                }
                for j in 0..6 {
                    for sign in [-1.0, 1.0] {
                        let along = |theta: f64| {
                            let mut x = q.to_vec();
                            x[j] += sign * theta;
                            x
                        };
                        if first_only.distances(&mut ctx, &along(0.005))[0] <= d1 + 1e-4 {
                            continue; // not away from the first
                        }
                        // The second point: on the way, where full-speed braking comes
                        // within its separation distance and quarter-speed braking keeps
                        // 15 mm more (the governor adds half a 0.02 rad step of lever).
                        let Some(p2) = (10..80)
                            .map(|k| Point3::from(wrist - e * (0.005 * k as f64)))
                            .find(|&p2| {
                                let per = with(p1, 0.0, p2);
                                let mut d = |theta: f64| per.distances(&mut ctx, &along(theta))[1];
                                let d0 = d(0.0);
                                d(0.005) < d0 - 1e-4
                                    && d0 > need(0.05) + 0.01
                                    && d(braking(s.joint_speed)) < need(0.05)
                                    && (0..=20).all(|i| {
                                        d(braking(0.25 * s.joint_speed) * i as f64 / 20.0)
                                            > need(0.05) + 0.015
                                    })
                            })
                        else {
                            continue;
                        };
                        let target = along(0.5);
                        let per = with(p1, 0.0, p2);
                        let current = per.distances(&mut ctx, &q);
                        let g = per.govern(&s, &mut ctx, &q, &target, &current, 0.0);
                        assert!(
                            !g.stopped && g.scale >= 0.25,
                            "joint {j}: held ({})",
                            g.scale
                        );
                        let coming = with(p1, 0.3, p2);
                        let current = coming.distances(&mut ctx, &q);
                        let g = coming.govern(&s, &mut ctx, &q, &target, &current, 0.0);
                        assert!(
                            g.stopped,
                            "joint {j}: moved with an approaching point violated"
                        );
                        found += 1;
                    }
                }
            }
        }
        assert!(found >= 2, "only {found} wedged cases built");
    }
}
