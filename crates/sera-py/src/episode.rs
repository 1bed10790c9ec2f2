//! The other pieces of sera's closed loop, for a loop of the user's own (another simulator,
//! a test of the controller step by step): a scenario drawn exactly as `sera run` draws it,
//! arm_1's behaviour stepped one simulator step at a time, and sera's own simulated
//! sensors. With them and [`crate::Controller`] a Python loop can replay sera's simulator
//! (the tests do, and compare the trace with `sera run`'s) or drive another one.

use numpy::ndarray::Array1;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use sera_scene::QueryContext;

use crate::{py_err, to_py, Scene};

/// A mode name as the CLI spells it.
pub(crate) fn mode(m: &str) -> PyResult<sera_sim::Mode> {
    match m {
        "a" | "A" => Ok(sera_sim::Mode::A),
        "b" | "B" => Ok(sera_sim::Mode::B),
        m => Err(PyValueError::new_err(format!("mode '{m}': a or b"))),
    }
}

/// A behaviour name as the CLI spells it.
pub(crate) fn behaviour(b: &str) -> PyResult<sera_sim::Behaviour> {
    match b {
        "scripted" => Ok(sera_sim::Behaviour::Scripted),
        "random" => Ok(sera_sim::Behaviour::Random),
        "adversarial" => Ok(sera_sim::Behaviour::Adversarial),
        "still" => Ok(sera_sim::Behaviour::Still),
        b => Err(PyValueError::new_err(format!(
            "behaviour '{b}': scripted, random, adversarial or still"
        ))),
    }
}

/// A joint vector of `dof` finite values, or a `ValueError` naming it.
pub(crate) fn joints(name: &str, v: &[f64], dof: usize) -> PyResult<Vec<f64>> {
    if v.len() != dof || v.iter().any(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{name}: expected {dof} finite joint values, got {v:?}"
        )));
    }
    Ok(v.to_vec())
}

/// One episode's definition, drawn from its seed exactly as `sera run` and `sera bench`
/// draw it: both arms' starts, arm_2's targets (end-effector positions and the joint goals
/// IK found), arm_1's behaviour, the simulator step and the time limit per target.
#[pyclass(module = "sera._sera", frozen)]
pub(crate) struct Scenario {
    pub(crate) inner: sera_sim::Scenario,
    scene: sera_scene::Scene,
}

#[pymethods]
impl Scenario {
    /// The scenario of `seed` in `mode` ("a": one target, "b": three) with arm_1's
    /// `behaviour` ("scripted", "random", "adversarial", "still").
    #[new]
    #[pyo3(signature = (scene, seed, mode="a", behaviour="scripted", time_limit=20.0))]
    fn new(
        scene: &Scene,
        seed: u64,
        mode: &str,
        behaviour: &str,
        time_limit: f64,
    ) -> PyResult<Self> {
        let (mode, behaviour) = (self::mode(mode)?, self::behaviour(behaviour)?);
        if !(time_limit.is_finite() && time_limit > 0.0) {
            return Err(PyValueError::new_err(format!(
                "time_limit = {time_limit}: a positive number of seconds"
            )));
        }
        if scene.inner.arms.len() != 2 {
            return Err(PyValueError::new_err(format!(
                "scene '{}' has {} arms; an episode needs two",
                scene.inner.name,
                scene.inner.arms.len()
            )));
        }
        let mut inner = sera_sim::generate(&scene.inner, seed, mode, behaviour);
        inner.time_limit_per_target_s = time_limit;
        Ok(Self {
            inner,
            scene: scene.inner.clone(),
        })
    }

    /// The seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// arm_1's start.
    #[getter]
    fn q1_start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.inner.q1_start.clone()).into_pyarray(py)
    }

    /// arm_2's start.
    #[getter]
    fn q2_start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.inner.q2_start.clone()).into_pyarray(py)
    }

    /// arm_2's targets, in order: a list of (end-effector position in the world, joint
    /// goal) pairs.
    #[allow(clippy::type_complexity)]
    #[getter]
    fn targets<'py>(
        &self,
        py: Python<'py>,
    ) -> Vec<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        self.inner
            .arm2_targets
            .iter()
            .map(|(xyz, q)| {
                (
                    Array1::from(xyz.to_vec()).into_pyarray(py),
                    Array1::from(q.clone()).into_pyarray(py),
                )
            })
            .collect()
    }

    /// The simulator step (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.dt
    }

    /// The time limit per arm_2 target (s).
    #[getter]
    fn time_limit(&self) -> f64 {
        self.inner.time_limit_per_target_s
    }

    /// Everything of the scenario as a dict (the fields of its JSON record).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v =
            serde_json::to_value(&self.inner).map_err(|e| PyValueError::new_err(e.to_string()))?;
        to_py(py, &v)
    }

    /// arm_1's behaviour at its start, to be stepped.
    fn arm1(&self) -> Arm1 {
        Arm1 {
            motion: sera_sim::Arm1Motion::new(&self.scene, &self.inner),
            scene: self.scene.clone(),
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(seed={}, mode={:?}, behaviour={:?}, targets={})",
            self.inner.seed,
            self.inner.mode,
            self.inner.behaviour,
            self.inner.arm2_targets.len()
        )
    }
}

/// arm_1's behaviour, one simulator step at a time: the same motion sera's simulator and
/// its omniscient planner play.
#[pyclass(module = "sera._sera", unsendable)]
pub(crate) struct Arm1 {
    motion: sera_sim::Arm1Motion,
    scene: sera_scene::Scene,
}

#[pymethods]
impl Arm1 {
    /// arm_1's joints after simulator step `step` (counted from 0) from `q1`, with arm_2
    /// heading to its `target`-th target; `q2` (arm_2's joints) is read by the adversary
    /// only.
    #[pyo3(signature = (q1, step, target, q2=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        q1: PyReadonlyArray1<'_, f64>,
        step: usize,
        target: usize,
        q2: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let dofs: Vec<usize> = self.scene.arms.iter().map(|a| a.robot.dof()).collect();
        let mut q1 = joints("q1", q1.as_slice()?, dofs[0])?;
        match q2 {
            Some(q2) => {
                let q2 = joints("q2", q2.as_slice()?, dofs[1])?;
                let mut ctx = QueryContext::new(&self.scene);
                self.motion
                    .step(&mut q1, step, target, Some((&mut ctx, &q2)));
            }
            None => self.motion.step(&mut q1, step, target, None),
        }
        Ok(Array1::from(q1).into_pyarray(py))
    }

    /// Where arm_1 is heading now.
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.motion.goal().to_vec()).into_pyarray(py)
    }
}

/// sera's simulated proximity sensors on arm_2 (the sensors of a sensors file, or one per
/// link face), read on the true scene: what arm_2 hears in sera's own simulator.
#[pyclass(module = "sera._sera", unsendable)]
pub(crate) struct Sensors {
    array: sera_sensors::SensorArray,
    scene: sera_scene::Scene,
}

#[pymethods]
impl Sensors {
    /// `sensors`: a sensors file (`sera place-sensors`), else one sensor per link face;
    /// `sensor`: "ultrasonic" or "tof"; `seed`: the noise's (an episode's seed in `sera run`).
    #[new]
    #[pyo3(signature = (scene, sensors=None, sensor="ultrasonic", seed=0))]
    fn new(scene: &Scene, sensors: Option<&str>, sensor: &str, seed: u64) -> PyResult<Self> {
        let model = crate::sensor_model(sensor)?;
        let sites =
            sera_bench::load::sites(&scene.inner, sensors.map(std::path::Path::new), "faces")
                .map_err(|e| py_err(&e))?;
        Ok(Self {
            array: sera_sensors::SensorArray::new(sites, model, seed),
            scene: scene.inner.clone(),
        })
    }

    /// How many sensors.
    fn __len__(&self) -> usize {
        self.array.sites.len()
    }

    /// The sensors due at time `t` (s) read with both arms at `q1`, `q2`: (their indices,
    /// their ranges in m — NaN for no echo, 0.0 for something inside the blind zone), the
    /// arguments `Controller.step` takes as `read` and `ranges`.
    #[allow(clippy::type_complexity)]
    fn poll<'py>(
        &mut self,
        py: Python<'py>,
        t: f64,
        q1: PyReadonlyArray1<'_, f64>,
        q2: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>)> {
        if !t.is_finite() {
            return Err(PyValueError::new_err(format!("t = {t}: not a finite time")));
        }
        let dofs: Vec<usize> = self.scene.arms.iter().map(|a| a.robot.dof()).collect();
        let q1 = joints("q1", q1.as_slice()?, dofs[0])?;
        let q2 = joints("q2", q2.as_slice()?, dofs[1])?;
        let mut ctx = QueryContext::new(&self.scene);
        ctx.set_configuration(&[&q1, &q2]);
        let mut readings = Vec::new();
        self.array.poll(t, &ctx, &mut readings);
        let idx: Vec<i64> = readings.iter().map(|r| r.sensor as i64).collect();
        let ranges: Vec<f64> = readings
            .iter()
            .map(|r| match (r.status, r.range_m) {
                (sera_sensors::Status::BelowMinRange, _) => 0.0,
                (_, Some(x)) => x,
                (_, None) => f64::NAN,
            })
            .collect();
        Ok((
            Array1::from(idx).into_pyarray(py),
            Array1::from(ranges).into_pyarray(py),
        ))
    }

    /// The sensor model's parameters.
    fn model<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        crate::model_dict(py, &self.array.model)
    }
}

/// `q` moved toward `goal` by at most `step` per joint along the straight line (how both
/// arms move in sera's simulator; `step` = speed × dt).
#[pyfunction]
pub(crate) fn move_toward<'py>(
    py: Python<'py>,
    q: PyReadonlyArray1<'_, f64>,
    goal: PyReadonlyArray1<'_, f64>,
    step: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let mut q = q.as_slice()?.to_vec();
    let goal = goal.as_slice()?;
    if goal.len() != q.len() || !(step.is_finite() && step >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "move_toward: q and goal of one length ({} and {}), step >= 0 (got {step})",
            q.len(),
            goal.len()
        )));
    }
    sera_sim::sim::move_toward(&mut q, goal, step);
    Ok(Array1::from(q).into_pyarray(py))
}
