//! arm_1 passing by, made by hand: a point on arm_1 closes in on arm_2's wrist at 0.15 m/s,
//! 12 cm away. Moving straight away from it, arm_2 is not slowed (speed and separation
//! monitoring stops what approaches, not what leaves); moving toward it, it is slowed or
//! stopped. Both governors: the paper's (`S` with arm_2's largest point speed) and the
//! directed one (feature `directional`).

use nalgebra::Point3;
use sera_scene::{QueryContext, Scene};
use sera_sensors::{face_centre_sites, UltrasonicModel};
use sera_sim::perception::{Obstacle, Perception};
use sera_sim::Separation;

/// arm_2's pose, the point and the twelve signed unit joint directions ranked by how much a
/// small step along each changes the distance to the point (most away first).
struct PassBy {
    perception: Perception,
    q: Vec<f64>,
    ranked: Vec<(f64, Vec<f64>)>,
}

fn pass_by() -> PassBy {
    let scene = Scene::builtin("dual_manipulator_h").unwrap();
    let sites = face_centre_sites(&scene, 1);
    let mut perception = Perception::new(
        &scene,
        1,
        sites,
        std::sync::Arc::new(UltrasonicModel::default()),
    )
    .unwrap();
    let q = vec![1.2, -0.3, 0.6, 0.0, 0.3, 0.0];
    let mut ctx = QueryContext::new(&scene);
    ctx.set_configuration(&[&[0.0; 6], &q]);
    let wrist = ctx.link_poses(1)[scene.arms[1].end_link.0]
        .translation
        .vector;
    // 12 cm from the wrist toward arm_1's side of the table (−x), closing in at 0.15 m/s (arm_2 flees faster).
    let p = Point3::from(wrist - nalgebra::Vector3::new(0.12, 0.0, 0.0));
    perception.remember([Obstacle {
        p,
        seen: 0.0,
        range: 0.1,
        v_h: 0.15,
    }]);
    let known = perception.known();
    let mut kctx = QueryContext::new(&known);
    let d0 = perception.distances(&mut kctx, &q)[0];
    assert!(d0 > 0.0 && d0 < 0.15, "the point is {d0} m from arm_2");
    let mut ranked: Vec<(f64, Vec<f64>)> = (0..12)
        .map(|k| {
            let mut u = vec![0.0; 6];
            u[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
            let probe: Vec<f64> = q.iter().zip(&u).map(|(a, b)| a + 0.005 * b).collect();
            (perception.distances(&mut kctx, &probe)[0] - d0, u)
        })
        .collect();
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    PassBy {
        perception,
        q,
        ranked,
    }
}

fn governed(rig: &PassBy, s: &Separation, u: &[f64]) -> sera_sim::perception::Governed {
    let known = rig.perception.known();
    let mut ctx = QueryContext::new(&known);
    let current = rig.perception.distances(&mut ctx, &rig.q);
    let target: Vec<f64> = rig.q.iter().zip(u).map(|(a, b)| a + 0.5 * b).collect();
    rig.perception
        .govern(s, &mut ctx, &rig.q, &target, &current, 0.0)
}

#[test]
fn moving_away_from_arm_1_passing_by_is_not_slowed_moving_toward_it_is() {
    let rig = pass_by();
    let (gain, away) = &rig.ranked[0];
    let (loss, toward) = &rig.ranked[11];
    assert!(*gain > 0.0 && *loss < 0.0, "gain {gain}, loss {loss}");
    println!("away {away:?} gains {} m/s at full speed", gain / 0.005);
    for (name, features) in [
        ("paper", Separation::paper()),
        (
            "directional",
            Separation {
                directional: true,
                ..Separation::default()
            },
        ),
    ] {
        let g = governed(&rig, &features, away);
        assert!(
            !g.stopped && (g.scale - 1.0).abs() < 1e-9,
            "{name}: moving away runs at {} of full speed (stopped {})",
            g.scale,
            g.stopped
        );
        // Full speed: the setpoint is a full step along `away`.
        let step = g
            .setpoint
            .iter()
            .zip(&rig.q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let s = Separation::default();
        assert!(
            (step - s.joint_speed * s.control_dt_s).abs() < 1e-9,
            "{name}: step {step}"
        );
        let g = governed(&rig, &features, toward);
        assert!(
            g.stopped || g.scale < 0.5,
            "{name}: moving toward a point closing in 12 cm away runs at {} of full speed",
            g.scale
        );
    }
}
