//! sera's obstacle memory (feature `memory`) against the paper's fixed 0.3 s, on readings
//! made by hand: what stands near stays, what a sensor sees past goes, the rest is forgotten
//! as before.

use sera_scene::Scene;
use sera_sensors::{face_centre_sites, Reading, Status, UltrasonicModel};
use sera_sim::perception::Perception;
use sera_sim::{Observation, Separation};

struct Rig {
    p: Perception,
    q: Vec<f64>,
    s: Separation,
}

impl Rig {
    fn new(s: Separation) -> Self {
        let scene = Scene::builtin("dual_manipulator_h").unwrap();
        let sites = face_centre_sites(&scene, 1);
        let p = Perception::new(
            &scene,
            1,
            sites,
            std::sync::Arc::new(UltrasonicModel::default()),
        )
        .unwrap();
        Self {
            p,
            q: vec![1.2, -0.3, 0.6, 0.0, 0.3, 0.0],
            s,
        }
    }

    fn read(&mut self, t: f64, readings: &[Reading]) {
        let obs = Observation {
            t,
            q: &self.q,
            target: &self.q,
            target_index: 0,
            readings,
            joint_states: &[],
        };
        self.p.sense(&obs, &self.s);
    }
}

fn echo(sensor: usize, t: f64, range: f64) -> Reading {
    Reading {
        sensor,
        time_s: t,
        range_m: Some(range),
        status: Status::Echo,
    }
}

fn silence(sensor: usize, t: f64) -> Reading {
    Reading {
        sensor,
        time_s: t,
        range_m: None,
        status: Status::NoEcho,
    }
}

/// A sensor whose echo at `range` the known geometry does not explain (it becomes a point).
fn free_sensor(range: f64) -> usize {
    (0..42)
        .find(|&k| {
            let mut r = Rig::new(Separation::paper());
            r.read(0.0, &[echo(k, 0.0, range)]);
            r.p.memory().len() == 1
        })
        .expect("some sensor looks into free space")
}

/// Three echoes of something standing 0.1 m in front of sensor `k` (a measured rate of 0).
fn see_standing(r: &mut Rig, k: usize, range: f64) {
    for i in 0..3 {
        let t = 0.05 * i as f64;
        r.read(t, &[echo(k, t, range)]);
    }
}

#[test]
fn a_standing_point_seen_near_stays_beyond_the_papers_memory() {
    let k = free_sensor(0.1);
    let mut sera = Rig::new(Separation::default());
    see_standing(&mut sera, k, 0.1);
    // The same place seen three times is one point, not three.
    assert_eq!(sera.p.memory().len(), 1);
    assert!(sera.p.memory()[0].v_h <= sera_sim::perception::STANDING_M_S);
    // 2 s later, nothing heard since (no reading falls on it): still there.
    sera.read(2.0, &[silence((k + 1) % 42, 2.0)]);
    assert_eq!(sera.p.memory().len(), 1, "a parked arm_1 stays remembered");
    // …until `memory_max_s`.
    sera.read(
        0.1 + sera.s.memory_max_s + 0.05,
        &[silence((k + 1) % 42, 11.0)],
    );
    assert!(sera.p.memory().is_empty());

    let mut paper = Rig::new(Separation::paper());
    see_standing(&mut paper, k, 0.1);
    assert_eq!(
        paper.p.memory().len(),
        3,
        "the paper's memory keeps every echo"
    );
    paper.read(2.0, &[silence((k + 1) % 42, 2.0)]);
    assert!(paper.p.memory().is_empty(), "forgotten after memory_s");
}

#[test]
fn a_sensor_that_sees_past_a_point_clears_it() {
    let k = free_sensor(0.1);
    for clearing in [echo(k, 1.0, 0.35), silence(k, 1.0)] {
        let mut r = Rig::new(Separation::default());
        see_standing(&mut r, k, 0.1);
        let old = r.p.memory()[0].p;
        r.read(1.0, &[clearing]);
        // Gone; what the echo saw farther is the one point left.
        assert!(
            r.p.memory().iter().all(|o| (o.p - old).norm() > 0.2),
            "{:?} sees past the point at 0.1 m",
            clearing.status
        );
        assert!(r.p.memory().len() <= 1);
    }
    // An echo at the point itself (or nearer) is no evidence against it.
    let mut r = Rig::new(Separation::default());
    see_standing(&mut r, k, 0.1);
    r.read(1.0, &[echo(k, 1.0, 0.1)]);
    assert_eq!(r.p.memory().len(), 1);
    // A lost reading neither.
    r.read(
        1.05,
        &[Reading {
            sensor: k,
            time_s: 1.05,
            range_m: None,
            status: Status::Dropout,
        }],
    );
    assert_eq!(r.p.memory().len(), 1);
}

#[test]
fn what_moves_or_is_seen_from_far_is_forgotten_as_before() {
    // Far: the cone's spread makes a point stand for a wide patch.
    let k = free_sensor(0.5);
    let mut r = Rig::new(Separation::default());
    see_standing(&mut r, k, 0.5);
    assert_eq!(r.p.memory().len(), 1);
    r.read(1.0, &[silence((k + 1) % 42, 1.0)]);
    assert!(r.p.memory().is_empty());
    // Approaching: 0.3 → 0.2 → 0.1 m in 0.1 s, 1 m/s.
    let k = free_sensor(0.1);
    let mut r = Rig::new(Separation::default());
    for (i, range) in [0.2, 0.15, 0.1].into_iter().enumerate() {
        let t = 0.05 * i as f64;
        r.read(t, &[echo(k, t, range)]);
    }
    assert!(r.p.memory().iter().any(|o| o.v_h > 0.5));
    r.read(1.0, &[silence((k + 1) % 42, 1.0)]);
    assert!(r.p.memory().is_empty(), "what approached has moved on");
}

#[test]
fn with_unseen_a_standing_point_keeps_the_extent_of_a_link_and_an_approaching_one_does_not() {
    let k = free_sensor(0.1);
    let with = Separation {
        unseen: true,
        ..Separation::default()
    };
    // Standing: three echoes at the same range.
    let radii = |features: Separation| {
        let mut r = Rig::new(features);
        see_standing(&mut r, k, 0.1);
        r.p.radii_uncapped(&r.s, 0.0, 0.1)
    };
    let (off, on) = (radii(Separation::default()), radii(with.clone()));
    assert_eq!(off.len(), 1);
    let u = Separation::default().unseen_m;
    assert!(u > 0.0);
    assert!((on[0] - off[0] - u).abs() < 1e-12, "{on:?} vs {off:?}");
    // Approaching at 1 m/s: its growth already covers what it brings; no extra ball.
    let approaching = |features: Separation| {
        let mut r = Rig::new(features);
        for (i, range) in [0.2, 0.15, 0.1].into_iter().enumerate() {
            let t = 0.05 * i as f64;
            r.read(t, &[echo(k, t, range)]);
        }
        r.p.radii_uncapped(&r.s, 0.0, 0.1)
    };
    assert_eq!(
        approaching(Separation::default()),
        approaching(with.clone())
    );
    // The cap at the arm's own distance still lets it move away.
    let mut r = Rig::new(with);
    see_standing(&mut r, k, 0.1);
    let current = [0.05];
    assert!(r.p.radii(&r.s, &current, 0.0, 0.1)[0] < 0.05);
}
