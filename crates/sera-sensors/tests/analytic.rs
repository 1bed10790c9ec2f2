//! The ultrasonic model against closed-form cases: a box straight ahead at a known range,
//! an object just outside / just inside the cone, nearer than the minimum range, beyond
//! the maximum range, a tilted wall entering the cone at its edge; and the sensor array's
//! period, noise, dropout and stuck faults.

mod common;
use common::{front_sensor, scene};
use sera_scene::{QueryContext, Scene};
use sera_sensors::{
    Echo, NoiseBurst, RangeSensor, SensorArray, Status, TargetFilter, UltrasonicModel,
};

fn echo_at(scene: &Scene, model: &UltrasonicModel, q: f64) -> Echo {
    let mut ctx = QueryContext::new(scene);
    ctx.set_configuration(&[&[q]]);
    model.echo(
        &ctx,
        &front_sensor(scene),
        TargetFilter::ALL,
        &model.bundle(),
    )
}

fn wall(x: f64, y: f64, z: f64, size: [f64; 3], rpy: [f64; 3]) -> String {
    format!("[[box]]\nname = \"b{x}_{y}\"\nsize = {size:?}\nxyz = [{x}, {y}, {z}]\nrpy = {rpy:?}\n")
}

#[test]
fn a_box_straight_ahead_reads_its_distance() {
    let s = scene(&wall(1.0, 0.0, 0.5, [0.2, 0.2, 0.2], [0.0; 3]));
    let m = UltrasonicModel::default();
    // Face at x = 0.05 + q, box front at 0.9.
    for q in [0.0, 0.3, -0.5] {
        match echo_at(&s, &m, q) {
            Echo::Range(r) => assert!((r - (0.85 - q)).abs() < 1e-12, "q {q}: {r}"),
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn an_object_just_outside_the_cone_gives_no_echo() {
    let m = UltrasonicModel::default(); // half-angle 7.5°
    let d = 1.0;
    // A 2 cm cube centred at distance d, its nearest edge 8° (outside) or 7° (inside) off axis.
    for (deg, expect_echo) in [(8.0f64, false), (7.0, true)] {
        let y_edge = (d - 0.05) * deg.to_radians().tan();
        let s = scene(&wall(d, y_edge + 0.01, 0.5, [0.02, 0.02, 0.02], [0.0; 3]));
        let e = echo_at(&s, &m, 0.0);
        assert_eq!(matches!(e, Echo::Range(_)), expect_echo, "{deg}°: {e:?}");
    }
}

#[test]
fn an_object_nearer_than_the_minimum_range_is_in_the_blind_zone() {
    let m = UltrasonicModel::default();
    // Box front 1 cm in front of the face (min range 2 cm).
    let s = scene(&wall(0.16, 0.0, 0.5, [0.2, 0.2, 0.2], [0.0; 3]));
    assert_eq!(echo_at(&s, &m, 0.0), Echo::BelowMinRange);
    // 3 cm: a valid echo.
    let s = scene(&wall(0.18, 0.0, 0.5, [0.2, 0.2, 0.2], [0.0; 3]));
    assert!(matches!(echo_at(&s, &m, 0.0), Echo::Range(r) if (r - 0.03).abs() < 1e-12));
}

#[test]
fn beyond_the_maximum_range_there_is_no_echo() {
    let m = UltrasonicModel::default();
    let s = scene(&wall(4.2, 0.0, 0.5, [0.2, 0.2, 0.2], [0.0; 3]));
    assert_eq!(echo_at(&s, &m, 0.0), Echo::NoEcho);
    let s = scene(&wall(4.1, 0.0, 0.5, [0.2, 0.2, 0.2], [0.0; 3]));
    assert!(matches!(echo_at(&s, &m, 0.0), Echo::Range(r) if (r - 3.95).abs() < 1e-12));
}

#[test]
fn a_tilted_wall_is_heard_where_it_enters_the_cone() {
    // A large thin wall whose normal makes beta = 30° with the boresight, its plane at
    // perpendicular distance D from the sensor. Its closest point is outside the 7.5° cone;
    // the nearest point in the cone is on the cone's edge nearest the normal:
    // range = D / cos(beta - alpha).
    let m = UltrasonicModel::default();
    let (beta, d_perp) = (30f64.to_radians(), 0.5);
    let n = nalgebra::Vector3::new(beta.cos(), beta.sin(), 0.0);
    let centre = nalgebra::Vector3::new(0.05, 0.0, 0.5) + n * (d_perp + 0.005);
    let s = scene(&wall(
        centre.x,
        centre.y,
        centre.z,
        [0.01, 3.0, 3.0],
        [0.0, 0.0, beta],
    ));
    let expected = d_perp / (beta - m.half_angle_rad()).cos();
    match echo_at(&s, &m, 0.0) {
        // Never nearer than the truth; within the bundle's azimuth spacing (15°) of it.
        Echo::Range(r) => assert!(
            r >= expected - 1e-9 && r < expected * 1.003,
            "{r} vs {expected}"
        ),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_sensor_does_not_hear_its_own_link_and_filters_apply() {
    let s = scene(&wall(1.0, 0.0, 0.5, [0.2, 0.2, 0.2], [0.0; 3]));
    let m = UltrasonicModel::default();
    let mut ctx = QueryContext::new(&s);
    ctx.set_configuration(&[&[0.0]]);
    let site = front_sensor(&s);
    // Statics filtered out: nothing left to hear.
    assert_eq!(
        m.echo(&ctx, &site, TargetFilter::OTHER_ARMS, &m.bundle()),
        Echo::NoEcho
    );
}

#[test]
fn the_array_reads_at_its_period_with_noise_and_faults() {
    let s = scene(&wall(1.0, 0.0, 0.5, [0.2, 0.2, 0.2], [0.0; 3]));
    let site = front_sensor(&s);
    let mut ctx = QueryContext::new(&s);
    ctx.set_configuration(&[&[0.0]]);
    let model = UltrasonicModel::default();
    let mut array = SensorArray::new(
        vec![site.clone(); 3],
        std::sync::Arc::new(model.clone()),
        42,
    );
    array.faults[1].dropout_probability = 1.0;
    array.faults[2].stuck_from_s = Some(0.5);
    array.faults[0].noise_burst = Some(NoiseBurst {
        from_s: 10.0,
        to_s: 20.0,
        sigma_m: 0.05,
    });
    let mut out = Vec::new();
    let dt = 0.005;
    for k in 0..=2000 {
        array.poll(k as f64 * dt, &ctx, &mut out);
    }
    // 10 s at a 50 ms period: 201 readings per sensor.
    let healthy: Vec<f64> = out
        .iter()
        .filter(|r| r.sensor == 0 && r.time_s < 10.0)
        .map(|r| r.range_m.unwrap())
        .collect();
    assert_eq!(out.iter().filter(|r| r.sensor == 0).count(), 201);
    let mean = healthy.iter().sum::<f64>() / healthy.len() as f64;
    let sd =
        (healthy.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / healthy.len() as f64).sqrt();
    assert!(
        (mean - 0.85).abs() < 0.002 && (sd - 0.003).abs() < 0.001,
        "mean {mean} sd {sd}"
    );
    assert!(out
        .iter()
        .filter(|r| r.sensor == 1)
        .all(|r| r.status == Status::Dropout));
    let stuck: Vec<_> = out
        .iter()
        .filter(|r| r.sensor == 2 && r.time_s >= 0.5)
        .collect();
    assert!(stuck
        .iter()
        .all(|r| r.status == Status::Stuck && r.range_m == stuck[0].range_m));
    // Same seed, same readings.
    let mut again = SensorArray::new(vec![site; 3], std::sync::Arc::new(model), 42);
    again.faults = array.faults.clone();
    let mut out2 = Vec::new();
    for k in 0..=2000 {
        again.poll(k as f64 * dt, &ctx, &mut out2);
    }
    assert_eq!(out, out2);
}

/// The silent faults of the campaign: a stuck sensor whose repeated value looks like an
/// ordinary echo, and a sensor reading at half its model's rate.
#[test]
fn silent_faults_look_like_healthy_readings() {
    let s = scene(&wall(1.0, 0.0, 0.5, [0.2, 0.2, 0.2], [0.0; 3]));
    let site = front_sensor(&s);
    let mut ctx = QueryContext::new(&s);
    ctx.set_configuration(&[&[0.0]]);
    let model = std::sync::Arc::new(UltrasonicModel::default());
    let mut array = SensorArray::new(vec![site.clone(); 2], model, 7);
    array.faults[0].stuck_from_s = Some(0.5);
    array.faults[0].stuck_silent = true;
    array.faults[1].period_factor = Some(2.0);
    let mut out = Vec::new();
    for k in 0..=2000 {
        array.poll(k as f64 * 0.005, &ctx, &mut out);
    }
    let stuck: Vec<_> = out
        .iter()
        .filter(|r| r.sensor == 0 && r.time_s >= 0.5)
        .collect();
    assert!(!stuck.is_empty());
    assert!(
        stuck
            .iter()
            .all(|r| r.status == Status::Echo && r.range_m == stuck[0].range_m),
        "a silent stuck sensor repeats one value as an ordinary echo"
    );
    // 10 s at twice the 50 ms period: 101 readings, not 201.
    assert_eq!(out.iter().filter(|r| r.sensor == 1).count(), 101);
}
