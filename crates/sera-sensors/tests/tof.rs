//! The time-of-flight sensor through the same seam as the ultrasonic one, against closed
//! form: its 25° field hears a box 10° off axis that the ultrasonic 15° cone misses, its
//! blind zone is 4 cm, its array reads at 30 Hz with σ 5 mm, and `Z_d` is three sigmas plus
//! the field's half width at the range.

mod common;
use common::{front_sensor, scene};
use std::sync::Arc;

use sera_scene::{QueryContext, Scene};
use sera_sensors::{
    Echo, RangeSensor, Sensor, SensorArray, TargetFilter, TofModel, UltrasonicModel,
};

fn cube(x: f64, y: f64, size: f64) -> String {
    format!("[[box]]\nname = \"c\"\nsize = [{size}, {size}, {size}]\nxyz = [{x}, {y}, 0.5]\n")
}

fn echo(s: &Scene, sensor: &dyn RangeSensor) -> Echo {
    let mut ctx = QueryContext::new(s);
    ctx.set_configuration(&[&[0.0]]);
    sensor.echo(&ctx, &front_sensor(s), TargetFilter::ALL, &sensor.bundle())
}

#[test]
fn the_wider_field_hears_what_the_ultrasonic_cone_misses() {
    let (tof, us) = (TofModel::default(), UltrasonicModel::default());
    // A 2 cm cube 1 m ahead whose nearest edge is 10° off axis: inside 12.5°, outside 7.5°.
    let d = 1.0;
    let y_edge = (d - 0.05) * 10f64.to_radians().tan();
    let s = scene(&cube(d, y_edge + 0.01, 0.02));
    assert!(
        matches!(echo(&s, &tof), Echo::Range(_)),
        "{:?}",
        echo(&s, &tof)
    );
    assert_eq!(echo(&s, &us), Echo::NoEcho);
    // Straight ahead both read the same exact range.
    let s = scene(&cube(1.0, 0.0, 0.2));
    for sensor in [&tof as &dyn RangeSensor, &us] {
        match echo(&s, sensor) {
            Echo::Range(r) => assert!((r - 0.85).abs() < 1e-12, "{}: {r}", sensor.kind()),
            e => panic!("{}: {e:?}", sensor.kind()),
        }
    }
}

#[test]
fn three_centimetres_is_in_the_blind_zone_of_the_tof_sensor_only() {
    // Front face at 0.05, the box's front 3 cm beyond it.
    let s = scene(&cube(0.13, 0.0, 0.1));
    assert_eq!(echo(&s, &TofModel::default()), Echo::BelowMinRange);
    match echo(&s, &UltrasonicModel::default()) {
        Echo::Range(r) => assert!((r - 0.03).abs() < 1e-12, "{r}"),
        e => panic!("{e:?}"),
    }
}

#[test]
fn the_array_reads_a_tof_sensor_at_thirty_hertz_with_its_noise() {
    let s = scene(&cube(1.0, 0.0, 0.2));
    let mut ctx = QueryContext::new(&s);
    ctx.set_configuration(&[&[0.0]]);
    let model: Sensor = Arc::new(TofModel::default());
    let mut array = SensorArray::new(vec![front_sensor(&s)], model, 7);
    let mut out = Vec::new();
    for k in 0..=20_000 {
        array.poll(k as f64 * 0.001, &ctx, &mut out);
    }
    // 20 s at 1/30 s: 601 readings.
    assert_eq!(out.len(), 601);
    let r: Vec<f64> = out.iter().map(|r| r.range_m.unwrap()).collect();
    let mean = r.iter().sum::<f64>() / r.len() as f64;
    let sd = (r.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
    assert!(
        (mean - 0.85).abs() < 0.001 && (sd - 0.005).abs() < 0.0007,
        "mean {mean} sd {sd}"
    );
}

#[test]
fn the_uncertainty_is_three_sigmas_and_the_half_width_of_the_field() {
    let tof = TofModel::default();
    for r in [0.1, 0.5, 2.0] {
        let expected = 3.0 * 0.005 + r * 12.5f64.to_radians().tan();
        assert!((tof.uncertainty_m(r) - expected).abs() < 1e-12);
    }
    assert_eq!(tof.record()["kind"], "tof");
    assert!((tof.period_s() - 1.0 / 30.0).abs() < 1e-15);
}
