//! Range readings per second for a full set of sensors on arm_2, one core.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use sera_scene::{QueryContext, Scene};
use serde::Serialize;

use super::time_ns;
use crate::BenchError;

/// `sera bench sensors`: the configuration pool's seed and the batches.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct SensorsSettings {
    /// Seed of the random configuration pool.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Timed batches; the median batch is reported.
    #[arg(long, default_value_t = 11)]
    pub batches: usize,
}

/// The figures of `sera bench sensors`.
#[derive(Debug, Clone, Serialize)]
pub struct SensorsReport {
    /// Scene name.
    pub scene: String,
    /// Sensors in the set: one at the centre of every face of arm_2's link cuboids.
    pub sensors: usize,
    /// Readings per second (every sensor hears every other body, bundle of rays included).
    pub readings_per_s: f64,
    /// Median ns per reading.
    pub reading_ns_median: f64,
    /// Full-set scans per second (one configuration update + every sensor read once).
    pub full_scans_per_s: f64,
    /// Share of readings with an echo.
    pub echo_share: f64,
    /// Threads used (1).
    pub threads: usize,
}

/// Runs the sensors benchmark on `scene` (two arms), one sensor at the centre of every face
/// of the adaptive arm's link boxes, each a `sensor`.
///
/// # Errors
/// [`BenchError::Invalid`] for a scene that is not a two-arm scene.
pub fn run(
    scene: &Scene,
    sensor: sera_sensors::Sensor,
    a: &SensorsSettings,
) -> Result<SensorsReport, BenchError> {
    use sera_sensors::{face_centre_sites, SensorArray, SensorSite, Status};
    if scene.arms.len() != 2 {
        return Err(BenchError::Invalid(
            "bench sensors needs a two-arm scene".into(),
        ));
    }
    let sites: Vec<SensorSite> = face_centre_sites(scene, sera_scene::ADAPTIVE);
    let n_sensors = sites.len();
    let mut array = SensorArray::new(sites, sensor, a.seed);
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let (arm1, arm2) = (
        &scene.arms[sera_scene::OTHER].robot,
        &scene.arms[sera_scene::ADAPTIVE].robot,
    );
    let pool: Vec<(Vec<f64>, Vec<f64>)> = (0..256)
        .map(|_| {
            (
                arm1.random_configuration(&mut rng),
                arm2.random_configuration(&mut rng),
            )
        })
        .collect();
    let mut ctx = QueryContext::new(scene);
    let mut out = Vec::with_capacity(n_sensors);
    let mut echoes = 0usize;
    let mut total = 0usize;
    let scan_ns = time_ns(a.batches, 200, |i| {
        let (q1, q2) = &pool[i % pool.len()];
        ctx.set_configuration(&[q1, q2]);
        out.clear();
        array.read_all(0.0, &ctx, &mut out);
        echoes += out.iter().filter(|r| r.status == Status::Echo).count();
        total += out.len();
    });
    Ok(SensorsReport {
        scene: scene.name.clone(),
        sensors: n_sensors,
        readings_per_s: 1e9 * n_sensors as f64 / scan_ns,
        reading_ns_median: scan_ns / n_sensors as f64,
        full_scans_per_s: 1e9 / scan_ns,
        echo_share: echoes as f64 / total.max(1) as f64,
        threads: 1,
    })
}
