//! `import sera`: sera's scene queries, VAE and roadmap planning from Python, on the
//! library crates — no logic of its own. Batched queries take numpy arrays, release the GIL
//! and run on every core; errors are Python exceptions with the command line's messages
//! (`FileNotFoundError` for a missing file, `ValueError` for bad input).

use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyFileNotFoundError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use sera_robot::chain;
use sera_robot::nalgebra;
use sera_scene::{PairMask, QueryContext};

mod episode;

/// A library error as the Python exception a user expects.
pub(crate) fn py_err(e: &(dyn std::error::Error + 'static)) -> PyErr {
    let mut cur: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(c) = cur {
        if let Some(io) = c.downcast_ref::<std::io::Error>() {
            if io.kind() == std::io::ErrorKind::NotFound {
                return PyFileNotFoundError::new_err(chain(e));
            }
        }
        cur = c.source();
    }
    let text = chain(e);
    if text.contains("No such file") || text.contains("not found") {
        return PyFileNotFoundError::new_err(text);
    }
    PyValueError::new_err(text)
}

/// JSON (from serde) as Python objects, through the `json` module.
pub(crate) fn to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let json = py.import("json")?;
    json.call_method1("loads", (v.to_string(),))
}

/// Two arms on a table: kinematics, collision and clearance.
#[pyclass(module = "sera._sera", frozen)]
pub(crate) struct Scene {
    pub(crate) inner: sera_scene::Scene,
}

impl Scene {
    fn arm(&self, arm: usize) -> PyResult<&sera_scene::Arm> {
        self.inner.arms.get(arm).ok_or_else(|| {
            PyValueError::new_err(format!(
                "arm {arm}: the scene has {} arms",
                self.inner.arms.len()
            ))
        })
    }

    fn dofs(&self) -> Vec<usize> {
        self.inner.arms.iter().map(|a| a.robot.dof()).collect()
    }

    /// Rows of `q` (N, dof1 + dof2) as one joint vector per arm, checked.
    fn rows(&self, q: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vec<f64>>> {
        let dofs = self.dofs();
        let width: usize = dofs.iter().sum();
        let a = q.as_array();
        if a.ncols() != width {
            return Err(PyValueError::new_err(format!(
                "configurations: expected shape (N, {width}) (the arms' {} joints side by side), got {:?}",
                dofs.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(" + "),
                a.shape()
            )));
        }
        let rows: Vec<Vec<f64>> = a.rows().into_iter().map(|r| r.to_vec()).collect();
        for (i, r) in rows.iter().enumerate() {
            let mut at = 0;
            let mut qs: Vec<&[f64]> = Vec::new();
            for d in &dofs {
                qs.push(&r[at..at + d]);
                at += d;
            }
            self.inner
                .check_joints(&qs)
                .map_err(|e| PyValueError::new_err(format!("row {i}: {}", chain(&e))))?;
        }
        Ok(rows)
    }

    fn split<'a>(&self, r: &'a [f64]) -> Vec<&'a [f64]> {
        let mut at = 0;
        self.dofs()
            .into_iter()
            .map(|d| {
                let s = &r[at..at + d];
                at += d;
                s
            })
            .collect()
    }
}

#[pymethods]
impl Scene {
    /// Loads `builtin:NAME` or a scene TOML file.
    #[staticmethod]
    fn load(spec: &str) -> PyResult<Self> {
        sera_scene::Scene::load(spec)
            .map(|inner| Self { inner })
            .map_err(|e| py_err(&e))
    }

    /// The scene's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// The arms' names, in role order (the other arm first, the adaptive one second).
    #[getter]
    fn arms(&self) -> Vec<String> {
        self.inner.arms.iter().map(|a| a.name.clone()).collect()
    }

    /// Joints of each arm.
    #[getter]
    fn dof(&self) -> Vec<usize> {
        self.dofs()
    }

    /// World pose of every link of arm `arm` at `q`: {link: 4×4 matrix}.
    fn fk<'py>(
        &self,
        py: Python<'py>,
        arm: usize,
        q: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let a = self.inner.arms.get(arm).ok_or_else(|| {
            PyValueError::new_err(format!(
                "arm {arm}: the scene has {} arms",
                self.inner.arms.len()
            ))
        })?;
        let q = q.as_slice()?.to_vec();
        let poses = a.robot.fk(&q).map_err(|e| py_err(&e))?;
        let out = PyDict::new(py);
        for (link, p) in a.robot.links.iter().zip(poses) {
            let m = (a.world_from_base * p).to_homogeneous();
            let arr = Array2::from_shape_fn((4, 4), |(i, j)| m[(i, j)]);
            out.set_item(&link.name, arr.into_pyarray(py))?;
        }
        Ok(out)
    }

    /// Collision and clearance of one configuration, with the fields of `sera check --json`.
    fn check<'py>(
        &self,
        py: Python<'py>,
        q1: PyReadonlyArray1<'_, f64>,
        q2: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (q1, q2) = (q1.as_slice()?.to_vec(), q2.as_slice()?.to_vec());
        let qs: [&[f64]; 2] = [&q1, &q2];
        self.inner
            .check_joints(&qs)
            .map_err(|e| PyValueError::new_err(chain(&e)))?;
        let mut ctx = QueryContext::new(&self.inner);
        let report = serde_json::json!({
            "scene": self.inner.name,
            "in_collision": ctx.in_collision_with(&qs, PairMask::ALL),
            "clearance": ctx.clearance_with(&qs, PairMask::ALL),
            "colliding_pairs": ctx.colliding_pairs(&qs, PairMask::ALL).iter()
                .map(|(x, y, k)| serde_json::json!({"a": x.to_string(), "b": y.to_string(), "kind": k}))
                .collect::<Vec<_>>(),
        });
        to_py(py, &report)
    }

    /// Whether each row of `q` (N, dof1 + dof2) collides (any pair: arms, table, self; with
    /// `arms_only` the two arms' link pairs only), on every core, without the GIL.
    #[pyo3(signature = (q, arms_only=false))]
    fn in_collision<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'_, f64>,
        arms_only: bool,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let rows = self.rows(&q)?;
        let mask = if arms_only {
            PairMask::ARM_ARM
        } else {
            PairMask::ALL
        };
        let out: Vec<bool> = py.allow_threads(|| {
            rows.par_iter()
                .map_init(
                    || QueryContext::new(&self.inner),
                    |ctx, r| ctx.in_collision_with(&self.split(r), mask),
                )
                .collect()
        });
        Ok(Array1::from(out).into_pyarray(py))
    }

    /// The clearance (m, 0 when colliding) of each row of `q` (N, dof1 + dof2) over every
    /// pair (with `arms_only` between the two arms), on every core, without the GIL.
    #[pyo3(signature = (q, arms_only=false))]
    fn clearance<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray2<'_, f64>,
        arms_only: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let rows = self.rows(&q)?;
        let mask = if arms_only {
            PairMask::ARM_ARM
        } else {
            PairMask::ALL
        };
        let out: Vec<f64> = py.allow_threads(|| {
            rows.par_iter()
                .map_init(
                    || QueryContext::new(&self.inner),
                    |ctx, r| ctx.clearance_with(&self.split(r), mask).distance_m,
                )
                .collect()
        });
        Ok(Array1::from(out).into_pyarray(py))
    }

    /// The world pose of arm `arm`'s root link (4×4), where another simulator places the
    /// arm's URDF.
    fn base<'py>(&self, py: Python<'py>, arm: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let a = self.arm(arm)?;
        Ok(matrix(&a.world_from_base).into_pyarray(py))
    }

    /// Arm `arm`'s joint limits (rad): (lower, upper).
    #[allow(clippy::type_complexity)]
    fn joint_limits<'py>(
        &self,
        py: Python<'py>,
        arm: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        let r = &self.arm(arm)?.robot;
        let lim = |f: fn(&sera_robot::JointLimits) -> f64| -> Vec<f64> {
            r.dof_joints
                .iter()
                .map(|j| f(&r.joints[j.0].limits))
                .collect()
        };
        Ok((
            Array1::from(lim(|l| l.lower)).into_pyarray(py),
            Array1::from(lim(|l| l.upper)).into_pyarray(py),
        ))
    }

    /// Arm `arm`'s joint names, in the order of its joint vector.
    fn joint_names(&self, arm: usize) -> PyResult<Vec<String>> {
        let r = &self.arm(arm)?.robot;
        Ok(r.dof_joints
            .iter()
            .map(|j| r.joints[j.0].name.clone())
            .collect())
    }

    /// Arm `arm`'s end-effector link (the one targets are for).
    fn end_link(&self, arm: usize) -> PyResult<String> {
        let a = self.arm(arm)?;
        Ok(a.robot.links[a.end_link.0].name.clone())
    }

    /// The static boxes (the table): a list of (name, full sizes, world pose 4×4).
    #[allow(clippy::type_complexity)]
    fn boxes<'py>(
        &self,
        py: Python<'py>,
    ) -> Vec<(String, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)> {
        self.inner
            .statics
            .iter()
            .map(|b| {
                (
                    b.name.clone(),
                    Array1::from(b.size.as_slice().to_vec()).into_pyarray(py),
                    matrix(&b.world_from_box).into_pyarray(py),
                )
            })
            .collect()
    }

    fn __repr__(&self) -> String {
        format!("Scene('{}', arms={:?})", self.inner.name, self.arms())
    }
}

/// Two float32 arrays returned together (means and log-variances, or joints and P(safe)).
type Pair2<'py, B> = PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, B>)>;

/// A trained VAE (`sera train`'s directory).
#[pyclass(module = "sera._sera", frozen)]
struct Model {
    vae: sera_vae::Vae,
    card: sera_vae::ModelCard,
}

#[pymethods]
impl Model {
    /// Loads a model directory (`model.safetensors` + `config.json`).
    #[staticmethod]
    fn load(dir: &str) -> PyResult<Self> {
        sera_vae::load(std::path::Path::new(dir))
            .map(|(vae, card)| Self { vae, card })
            .map_err(|e| py_err(&e))
    }

    /// Latent dimension.
    #[getter]
    fn latent(&self) -> usize {
        self.vae.config.latent
    }

    /// The joint columns it was trained on.
    #[getter]
    fn joint_columns(&self) -> Vec<String> {
        self.card.joint_columns.clone()
    }

    /// Posterior means and log-variances (N, latent) of raw rows (N, joints + 1: the
    /// joints, then the flag, 1 safe / 0 colliding).
    fn encode<'py>(
        &self,
        py: Python<'py>,
        rows: PyReadonlyArray2<'_, f32>,
    ) -> Pair2<'py, PyArray2<f32>> {
        let (w, l) = (self.vae.config.width(), self.vae.config.latent);
        let a = rows.as_array();
        if a.ncols() != w {
            return Err(PyValueError::new_err(format!(
                "rows: expected shape (N, {w}) (joints then flag), got {:?}",
                a.shape()
            )));
        }
        let raw: Vec<f32> = a.iter().copied().collect();
        if let Some(i) = raw.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "rows: value {i} is not finite"
            )));
        }
        let n = a.nrows();
        let (mut mean, mut logvar) = (vec![0f32; n * l], vec![0f32; n * l]);
        py.allow_threads(|| {
            self.vae.encode_batch(
                &raw,
                &mut mean,
                &mut logvar,
                &mut sera_vae::Scratch::default(),
            )
        });
        let m = Array2::from_shape_vec((n, l), mean)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let v = Array2::from_shape_vec((n, l), logvar)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((m.into_pyarray(py), v.into_pyarray(py)))
    }

    /// Joints (N, joints) and the probability of "safe" (N,) decoded from latents
    /// (N, latent).
    fn decode<'py>(
        &self,
        py: Python<'py>,
        z: PyReadonlyArray2<'_, f32>,
    ) -> Pair2<'py, PyArray1<f32>> {
        let (j, l) = (self.vae.config.joints, self.vae.config.latent);
        let a = z.as_array();
        if a.ncols() != l {
            return Err(PyValueError::new_err(format!(
                "z: expected shape (N, {l}), got {:?}",
                a.shape()
            )));
        }
        let zs: Vec<f32> = a.iter().copied().collect();
        if let Some(i) = zs.iter().position(|x| !x.is_finite()) {
            return Err(PyValueError::new_err(format!("z: value {i} is not finite")));
        }
        let n = a.nrows();
        let (mut joints, mut flag) = (vec![0f32; n * j], vec![0f32; n]);
        py.allow_threads(|| {
            self.vae.decode_batch(
                &zs,
                &mut joints,
                &mut flag,
                &mut sera_vae::Scratch::default(),
            )
        });
        let jt = Array2::from_shape_vec((n, j), joints)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok((jt.into_pyarray(py), Array1::from(flag).into_pyarray(py)))
    }
}

/// A roadmap of the adaptive arm (`sera build-graph`'s directory) on its scene.
#[pyclass(module = "sera._sera", frozen)]
struct Roadmap {
    roadmap: sera_graph::Roadmap,
    scene: sera_scene::Scene,
}

#[pymethods]
impl Roadmap {
    /// Loads the roadmap in `dir` for `scene`.
    #[staticmethod]
    fn load(dir: &str, scene: &Scene) -> PyResult<Self> {
        sera_bench::load::roadmap(&scene.inner, std::path::Path::new(dir))
            .map(|roadmap| Self {
                roadmap,
                scene: scene.inner.clone(),
            })
            .map_err(|e| py_err(&e))
    }

    /// Nodes.
    #[getter]
    fn nodes(&self) -> usize {
        self.roadmap.nodes.len()
    }

    /// Edges.
    #[getter]
    fn edges(&self) -> usize {
        self.roadmap.edges.len()
    }

    /// A path from joint vector `start` to `goal` on the roadmap (A*, nothing blocked):
    /// {"waypoints": (K, dof) array, "cost": joint-space length, "times": seconds at
    /// 1 rad/s and 2 rad/s²}.
    fn plan<'py>(
        &self,
        py: Python<'py>,
        start: PyReadonlyArray1<'_, f64>,
        goal: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let arm = &self.scene.arms[self.roadmap.arm];
        let (s, g) = (start.as_slice()?.to_vec(), goal.as_slice()?.to_vec());
        for (name, q) in [("start", &s), ("goal", &g)] {
            arm.robot
                .check_joints(q)
                .map_err(|e| PyValueError::new_err(format!("{name}: {}", chain(&e))))?;
        }
        let planner =
            sera_graph::Planner::new(&self.roadmap, &self.scene).map_err(|e| py_err(&e))?;
        let out = planner.plan(&s, &g, &vec![false; self.roadmap.nodes.len()], true);
        if out.status != sera_graph::plan::PlanStatus::Solved {
            return Err(PyValueError::new_err(format!("no plan: {:?}", out.status)));
        }
        let traj = sera_graph::Trajectory::new(out.waypoints.clone(), 1.0, 2.0);
        let dof = arm.robot.dof();
        let k = out.waypoints.len();
        let flat: Vec<f64> = out.waypoints.iter().flatten().copied().collect();
        let w = Array2::from_shape_vec((k, dof), flat)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("waypoints", w.into_pyarray(py))?;
        d.set_item("cost", out.cost)?;
        d.set_item("times", Array1::from(traj.times.clone()).into_pyarray(py))?;
        d.set_item("duration_s", traj.duration())?;
        Ok(d)
    }
}

/// A sensor kind's model: "ultrasonic" (the paper's) or "tof".
pub(crate) fn sensor_model(kind: &str) -> PyResult<sera_sensors::Sensor> {
    match kind {
        "ultrasonic" => Ok(std::sync::Arc::new(sera_sensors::UltrasonicModel::default())),
        "tof" => Ok(std::sync::Arc::new(sera_sensors::TofModel::default())),
        other => Err(PyValueError::new_err(format!(
            "sensor '{other}': one of ultrasonic, tof"
        ))),
    }
}

/// A sensor model's parameters as a dict (see `Controller.sensor_model`).
pub(crate) fn model_dict<'py>(
    py: Python<'py>,
    m: &sera_sensors::Sensor,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("kind", m.kind())?;
    d.set_item("period_s", m.period_s())?;
    d.set_item("half_angle_rad", m.half_angle_rad())?;
    d.set_item("min_range_m", m.min_range_m())?;
    d.set_item("max_range_m", m.max_range_m())?;
    d.set_item("noise_sigma_m", m.noise_sigma_m())?;
    let b = m.bundle();
    let a = Array2::from_shape_fn((b.len(), 3), |(k, i)| b[k][i]);
    d.set_item("bundle", a.into_pyarray(py))?;
    Ok(d)
}

/// A pose as a 4×4 array.
fn matrix(p: &nalgebra::Isometry3<f64>) -> Array2<f64> {
    let m = p.to_homogeneous();
    Array2::from_shape_fn((4, 4), |(i, j)| m[(i, j)])
}

/// SERA's controller, for a loop of the user's own (another simulator, a real robot): each
/// control cycle, the arm's joints, its target and the sensors' new ranges in, the next
/// setpoint out. The sensors are those of a sensors file (`sera place-sensors`) or one per
/// link face; their order is the order of the ranges.
#[pyclass(module = "sera._sera", unsendable)]
struct Controller {
    // Declared first, dropped first: it borrows `roadmap`.
    inner: sera_sim::SeraController<'static>,
    roadmap: std::sync::Arc<sera_graph::Roadmap>,
    sites: Vec<sera_sensors::SensorSite>,
    model: sera_sensors::Sensor,
    arm: sera_scene::Arm,
    dof: usize,
}

#[pymethods]
impl Controller {
    /// `sensor`: "ultrasonic" (the paper's) or "tof"; `settings`: a settings JSON file of
    /// `sera run --settings`.
    #[new]
    #[pyo3(signature = (scene, roadmap, sensors=None, sensor="ultrasonic", settings=None))]
    fn new(
        scene: &Scene,
        roadmap: &Roadmap,
        sensors: Option<&str>,
        sensor: &str,
        settings: Option<&str>,
    ) -> PyResult<Self> {
        let model = sensor_model(sensor)?;
        let sites =
            sera_bench::load::sites(&scene.inner, sensors.map(std::path::Path::new), "faces")
                .map_err(|e| py_err(&e))?;
        let settings = match settings {
            Some(p) => {
                sera_bench::load::settings(std::path::Path::new(p)).map_err(|e| py_err(&e))?
            }
            None => sera_sim::SeraSettings::default(),
        };
        let shared = std::sync::Arc::new(roadmap.roadmap.clone());
        // SAFETY: the roadmap lives on the heap behind `shared`, which this struct keeps
        // and never replaces; `inner` is declared before it and so dropped before it.
        let borrowed: &'static sera_graph::Roadmap = unsafe { &*std::sync::Arc::as_ptr(&shared) };
        let arm = scene.arm(roadmap.roadmap.arm)?.clone();
        let dof = arm.robot.dof();
        let inner = sera_sim::SeraController::new(
            &scene.inner,
            borrowed,
            sites.clone(),
            model.clone(),
            settings,
        )
        .map_err(|e| py_err(&e))?;
        Ok(Self {
            inner,
            roadmap: shared,
            sites,
            model,
            arm,
            dof,
        })
    }

    /// How many sensors (the length of `ranges`).
    #[getter]
    fn sensors(&self) -> usize {
        self.sites.len()
    }

    /// Each sensor's name (`arm_2/link3/+x@(…)`) and link, in the order of `ranges`.
    fn sensor_names(&self) -> Vec<(String, String)> {
        self.sites
            .iter()
            .map(|s| (s.name.clone(), self.arm.robot.links[s.link.0].name.clone()))
            .collect()
    }

    /// Each sensor's pose in the world with arm_2 at `q` (N, 4, 4): origin on its link's
    /// face, boresight along the frame's x axis — where another simulator casts its rays.
    fn sensor_frames<'py>(
        &self,
        py: Python<'py>,
        q: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let q = episode::joints("q", q.as_slice()?, self.dof)?;
        let poses = self.arm.robot.fk(&q).map_err(|e| py_err(&e))?;
        let frames: Vec<nalgebra::Matrix4<f64>> = self
            .sites
            .iter()
            .map(|s| {
                (self.arm.world_from_base * poses[s.link.0] * s.link_from_sensor).to_homogeneous()
            })
            .collect();
        let a = numpy::ndarray::Array3::from_shape_fn((frames.len(), 4, 4), |(k, i, j)| {
            frames[k][(i, j)]
        });
        Ok(a.into_pyarray(py))
    }

    /// The sensor model's parameters (`kind`, `period_s`, `half_angle_rad`, `min_range_m`,
    /// `max_range_m`, `noise_sigma_m`, and `bundle`: the ray directions sera casts in the
    /// sensor frame, (K, 3)).
    fn sensor_model<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        model_dict(py, &self.model)
    }

    /// The next setpoint (joint vector) at time `t` (s) from joints `q` toward `target`
    /// (the `target_index`-th of the task); `ranges`: this cycle's new readings (m; NaN = no
    /// echo, below the minimum range = something in the blind zone), one per sensor or, with
    /// `read`, those of the sensors it names; `None` when no sensor read in this cycle.
    #[pyo3(signature = (t, q, target, target_index=0, ranges=None, read=None))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        q: PyReadonlyArray1<'_, f64>,
        target: PyReadonlyArray1<'_, f64>,
        target_index: usize,
        ranges: Option<PyReadonlyArray1<'_, f64>>,
        read: Option<PyReadonlyArray1<'_, i64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = episode::joints("q", q.as_slice()?, self.dof)?;
        let target = episode::joints("target", target.as_slice()?, self.dof)?;
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t = {t}: not a finite time")));
        }
        let n = self.sites.len();
        let ranges: Vec<f64> = match &ranges {
            Some(r) => r.as_slice()?.to_vec(),
            None => Vec::new(),
        };
        let which: Vec<usize> = match &read {
            Some(idx) => {
                let idx = idx.as_slice()?;
                if idx.len() != ranges.len() {
                    return Err(PyValueError::new_err(format!(
                        "read: {} sensor indices for {} ranges",
                        idx.len(),
                        ranges.len()
                    )));
                }
                let mut w = Vec::with_capacity(idx.len());
                for (k, &i) in idx.iter().enumerate() {
                    match usize::try_from(i) {
                        Ok(i) if i < n => w.push(i),
                        _ => {
                            return Err(PyValueError::new_err(format!(
                                "read[{k}] = {i}: a sensor index in 0..{n}"
                            )))
                        }
                    }
                }
                w
            }
            None if ranges.is_empty() => Vec::new(),
            None if ranges.len() == n => (0..n).collect(),
            None => {
                return Err(PyValueError::new_err(format!(
                    "ranges: expected {n} (one per sensor), got {} (or give `read`)",
                    ranges.len()
                )))
            }
        };
        let min_range = self.model.min_range_m();
        let mut readings = Vec::with_capacity(which.len());
        for (k, (&i, &x)) in which.iter().zip(&ranges).enumerate() {
            let (range_m, status) = if x.is_nan() {
                (None, sera_sensors::Status::NoEcho)
            } else if x.is_finite() && x >= min_range {
                (Some(x), sera_sensors::Status::Echo)
            } else if x.is_finite() && x >= 0.0 {
                (None, sera_sensors::Status::BelowMinRange)
            } else {
                return Err(PyValueError::new_err(format!(
                    "ranges[{k}] = {x}: a range is >= 0 m (below {min_range} m: something \
                     inside the blind zone), or NaN for no echo"
                )));
            };
            readings.push(sera_sensors::Reading {
                sensor: i,
                time_s: t,
                range_m,
                status,
            });
        }
        let obs = sera_sim::Observation {
            t,
            q: &q,
            target: &target,
            target_index,
            readings: &readings,
            joint_states: &[],
        };
        use sera_sim::Controller as _;
        let setpoint = self.inner.step(&obs);
        Ok(Array1::from(setpoint).into_pyarray(py))
    }

    /// The controller's state: sensed distance, safety distance, speed scale, stopped,
    /// evading, and its counters.
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        use sera_sim::Controller as _;
        let t = self.inner.telemetry();
        let s = self.inner.stats();
        let d = PyDict::new(py);
        d.set_item("sensed_distance_m", t.sensed_distance_m)?;
        d.set_item("safety_m", t.safety_m)?;
        d.set_item("speed_scale", t.speed_scale)?;
        d.set_item("stopped", t.stopped)?;
        d.set_item("evading", t.evading)?;
        d.set_item("replans", s.replans)?;
        d.set_item("stops", s.stops)?;
        d.set_item("evasions", s.evasions)?;
        d.set_item("compute_s", s.plan_ns as f64 / 1e9)?;
        d.set_item("obstacles", self.inner.obstacles().len())?;
        d.set_item("roadmap_nodes", self.roadmap.nodes.len())?;
        Ok(d)
    }
}

/// Generates a labelled dataset into `out` (what `sera generate` writes: Parquet, or CSV
/// with `csv=True`) and returns its `meta.json` as a dict. The GIL is released while it runs.
#[pyfunction]
#[pyo3(signature = (scene, samples, out, seed=0, csv=false, threads=None))]
fn generate<'py>(
    py: Python<'py>,
    scene: &str,
    samples: u64,
    out: &str,
    seed: u64,
    csv: bool,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let spec = sera_dataset::DatasetSpec {
        samples,
        seed,
        ..sera_dataset::DatasetSpec::default()
    };
    let opts = sera_dataset::run::RunOptions {
        out: out.into(),
        format: if csv {
            sera_dataset::io::Format::Csv
        } else {
            sera_dataset::io::Format::Parquet
        },
        shard: None,
        resume: false,
        command: vec!["python".into(), "sera.generate".into()],
        scene_spec: scene.into(),
    };
    let meta = py
        .allow_threads(|| {
            sera_pipeline::dataset::generate(&spec, &opts, threads, &sera_pipeline::Silent)
        })
        .map_err(|e| py_err(&e))?;
    let v = serde_json::to_value(&meta).map_err(|e| PyValueError::new_err(e.to_string()))?;
    to_py(py, &v)
}

/// Closed-loop episodes of one method against arm_1 in sera's simulator (what `sera run`
/// runs): seeds `seed … seed + episodes - 1` of `mode` ("a" | "b") and `behaviour`
/// ("scripted" | "random" | "adversarial" | "still"); returns one record per episode (the
/// fields of `sera run --json`'s `episodes_detail`). The GIL is released while they run.
#[pyfunction]
#[pyo3(signature = (model, graph, mode="a", behaviour="scripted", seed=0, episodes=1, method="sera", sera_graph=None, certify=false, time_limit=20.0, threads=None))]
#[allow(clippy::too_many_arguments)]
fn run_episodes<'py>(
    py: Python<'py>,
    model: &str,
    graph: &str,
    mode: &str,
    behaviour: &str,
    seed: u64,
    episodes: u64,
    method: &str,
    sera_graph: Option<&str>,
    certify: bool,
    time_limit: f64,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let bad = |m: String| PyValueError::new_err(m);
    let (mode, behaviour) = (episode::mode(mode)?, episode::behaviour(behaviour)?);
    let method = sera_bench::Method::parse(method).map_err(|e| py_err(&e))?;
    let inputs = sera_pipeline::inputs::InputRequest {
        graph: Some(graph.into()),
        sera_graph: sera_graph.map(Into::into),
        ..sera_pipeline::inputs::InputRequest::new(model.into())
    };
    let loaded = sera_pipeline::inputs::load(&inputs, &[method], seed, &sera_pipeline::Silent)
        .map_err(|e| py_err(&e))?;
    let req = sera_pipeline::episodes::RunRequest {
        loaded: &loaded,
        exp: sera_bench::Experiment {
            methods: vec![method],
            modes: vec![mode],
            behaviours: vec![behaviour],
            first_seed: seed,
            trials: episodes,
            time_limit_s: time_limit,
            certify,
            omniscient: Default::default(),
            log_every: 10,
            shard: sera_bench::Shard::ALL,
            faults: sera_sim::SensorFaults::None,
        },
        out: None,
        plots: 0,
        threads,
    };
    let ran = py
        .allow_threads(|| sera_pipeline::episodes::run(&req, &sera_pipeline::Silent))
        .map_err(|e| py_err(&e))?;
    let v = serde_json::to_value(&ran.episodes).map_err(|e| bad(e.to_string()))?;
    to_py(py, &v)
}

/// Table 1 (what `sera bench table1` runs): `methods` (comma-separated; default: sera,
/// sera-paper, drrt, mpnet when `mpnet` is given, sera-joint, omniscient) on modes A and B of
/// `behaviours`, `trials` certified seeds per cell from `seed`. Returns the table as a dict
/// (the fields of `table1.json`: `cells`, `certified`, `episodes`, … and `markdown`); with
/// `out`, also writes `table1.json`, `table1.md` and its figures there. The GIL is released
/// while it runs.
#[pyfunction]
#[pyo3(signature = (model, graph, sera_graph=None, mpnet=None, trials=100, seed=0, behaviours="scripted,random,adversarial", methods=None, time_limit=20.0, out=None, threads=None))]
#[allow(clippy::too_many_arguments)]
fn table1<'py>(
    py: Python<'py>,
    model: &str,
    graph: &str,
    sera_graph: Option<&str>,
    mpnet: Option<&str>,
    trials: u64,
    seed: u64,
    behaviours: &str,
    methods: Option<&str>,
    time_limit: f64,
    out: Option<&str>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let behaviours = behaviours
        .split(',')
        .map(|b| episode::behaviour(b.trim()))
        .collect::<PyResult<Vec<_>>>()?;
    let named = methods
        .map(|m| {
            m.split(',')
                .map(|m| sera_bench::Method::parse(m.trim()).map_err(|e| py_err(&e)))
                .collect::<PyResult<Vec<_>>>()
        })
        .transpose()?;
    let methods = sera_pipeline::table1::methods(named, mpnet.is_some());
    let exp = sera_bench::Experiment::table1(methods, behaviours, seed, trials, time_limit);
    exp.validate().map_err(|e| py_err(&e))?;
    let inputs = sera_pipeline::inputs::InputRequest {
        graph: Some(graph.into()),
        sera_graph: sera_graph.map(Into::into),
        mpnet: mpnet.map(Into::into),
        ..sera_pipeline::inputs::InputRequest::new(model.into())
    };
    let sources = sera_pipeline::table1::TableSources {
        model: Some(model.into()),
        graph: Some(graph.into()),
        sera_graph: sera_graph.map(Into::into),
        mpnet: mpnet.map(Into::into),
    };
    let table = py
        .allow_threads(
            || -> Result<sera_bench::Table1, sera_pipeline::PipelineError> {
                let silent = &sera_pipeline::Silent;
                let loaded = sera_pipeline::inputs::load(&inputs, &exp.methods, seed, silent)?;
                let t = sera_pipeline::table1::run(&loaded, exp, &sources, threads, silent)?;
                if let Some(out) = out {
                    sera_pipeline::table1::write(&t, std::path::Path::new(out))?;
                }
                Ok(t)
            },
        )
        .map_err(|e| py_err(&e))?;
    let mut v = serde_json::to_value(&table).map_err(|e| PyValueError::new_err(e.to_string()))?;
    v["markdown"] = serde_json::Value::String(table.markdown());
    to_py(py, &v)
}

/// The native module.
#[pymodule]
fn _sera(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scene>()?;
    m.add_class::<Model>()?;
    m.add_class::<Roadmap>()?;
    m.add_class::<Controller>()?;
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(run_episodes, m)?)?;
    m.add_function(wrap_pyfunction!(table1, m)?)?;
    m.add_class::<episode::Scenario>()?;
    m.add_class::<episode::Arm1>()?;
    m.add_class::<episode::Sensors>()?;
    m.add_function(wrap_pyfunction!(episode::move_toward, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
