//! Sensor placement end to end (the paper's Algorithm block 1 and sera's method, compared):
//! from the contacts and collision events of a dataset to the `sensors.json` both methods
//! are scored in — the paper's E\[Px,Py\] per face of the three longest links, and the fewest
//! sites greedy coverage needs to hear most collisions in time.

use sera_scene::Scene;

use crate::file::{MethodReport, SensorsFile};
use crate::placement::{
    candidates, coverage_matrix, curve, greedy, paper_sites, tag_faces, CollisionEvent,
    FaceContacts, LinkContact, PlacementSettings,
};
use crate::site::SensorSite;
use crate::ultrasonic::UltrasonicModel;

/// What [`place`] chose, and what its figures need.
#[derive(Debug, Clone)]
pub struct Placement {
    /// The sensors file (its `data` left for the caller to name).
    pub file: SensorsFile,
    /// The training contacts, face by face.
    pub tagged: Vec<FaceContacts>,
    /// The paper's sites.
    pub paper: Vec<SensorSite>,
    /// The greedy coverage sites (what the planner mounts).
    pub chosen: Vec<SensorSite>,
}

fn face_summary(scene: &Scene, f: &FaceContacts) -> (String, usize, f64, f64) {
    let n = f.uv.len();
    let (su, sv) = f.uv.iter().fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    let d = n.max(1) as f64;
    (f.face.name(scene), n, su / d, sv / d)
}

/// Places sensors on `arm` of `scene` by both methods, scoring every candidate on the
/// `train` events (`progress(done, total)` as they are scored, from worker threads) and
/// both choices on `train` and the held-out `test` events, with the ultrasonic model.
pub fn place(
    scene: &Scene,
    arm: usize,
    contacts: &[LinkContact],
    train: &[CollisionEvent],
    test: &[CollisionEvent],
    settings: &PlacementSettings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Placement {
    let model = UltrasonicModel::default();
    let tagged = tag_faces(scene, arm, contacts);
    let paper: Vec<SensorSite> = paper_sites(scene, arm, &tagged, 3)
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    let cands = candidates(scene, arm, settings);
    let quiet = |_: usize, _: usize| {};
    let cover_train = coverage_matrix(scene, &model, &cands, train, settings, progress);
    let (picked, greedy_train) = greedy(&cover_train, settings.target_share, settings.max_sensors);
    let chosen: Vec<SensorSite> = picked.iter().map(|&c| cands[c].clone()).collect();
    let in_order = |n: usize| (0..n).collect::<Vec<usize>>();
    let score = |sites: &[SensorSite], events: &[CollisionEvent]| {
        curve(
            &coverage_matrix(scene, &model, sites, events, settings, &quiet),
            &in_order(sites.len()),
        )
    };
    let greedy_test = score(&chosen, test);
    let (paper_train, paper_test) = (score(&paper, train), score(&paper, test));
    let records = |v: &[SensorSite]| v.iter().map(|s| s.record(scene)).collect::<Vec<_>>();
    let file = SensorsFile {
        data: String::new(),
        model,
        settings: settings.clone(),
        events: [train.len(), test.len()],
        contacts: contacts.len(),
        sensors: records(&chosen),
        methods: vec![
            MethodReport {
                method: "greedy coverage (sera)".into(),
                sensors: records(&chosen),
                train_curve: greedy_train,
                test_curve: greedy_test,
            },
            MethodReport {
                method: "paper: E[Px,Py] per face of the 3 longest links".into(),
                sensors: records(&paper),
                train_curve: paper_train,
                test_curve: paper_test,
            },
        ],
        faces: tagged.iter().map(|f| face_summary(scene, f)).collect(),
    };
    Placement {
        file,
        tagged,
        paper,
        chosen,
    }
}
