//! `auv_dgm._auv_dgm`: the Python bindings of the `auv_dgm` library (PyO3, numpy).
//!
//! Every function calls the same library code as the command line, so the answers are the
//! command line's: `Model.control` is `plan`'s control, `evaluate` gives `evaluate --json`'s
//! numbers, `optimal` the `optimal` command's. Arrays come in as float64 (other dtypes and
//! sequences are converted; C-contiguous float64 arrays are read in place) and go out as
//! float64 arrays that own the engine's buffers (no copy). Long calls release the GIL.
//! Library errors become `ValueError`, `FileNotFoundError`, `PermissionError`, `OSError`,
//! `FloatingPointError` (a diverged run) or `KeyboardInterrupt` (an interrupted run), with the
//! command line's message.

use auv_dgm::config::{Config, Overrides, Preset};
use auv_dgm::control::evaluate::{MAX_STATE_MAGNITUDE, Protocol, outside_domain_warning};
use auv_dgm::control::optimal::{OptimiserSettings, Optimum, add_optimum, optimise};
use auv_dgm::control::plan::{Plan, plan};
use auv_dgm::control::policy::{DgmPolicy, Policy};
use auv_dgm::model::disturbance::{Disturbance, DisturbanceName};
use auv_dgm::model::problem::optimal_control;
use auv_dgm::model::vehicle::{Dynamics, State, distance_to};
use auv_dgm::train::checkpoint::{LoadedModel, load_model_with};
use auv_dgm::train::{RunDir, RunOptions, resume_dir, train_to_dir};
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{
    PyFileNotFoundError, PyFloatingPointError, PyIsADirectoryError, PyKeyboardInterrupt, PyOSError,
    PyPermissionError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The Python exception for a library error, with the command line's message.
fn py_err(e: auv_dgm::Error) -> PyErr {
    use std::io::ErrorKind as K;
    let message = e.to_string();
    match &e {
        auv_dgm::Error::Io { cause, .. } => match cause.kind() {
            K::NotFound => PyFileNotFoundError::new_err(message),
            K::PermissionDenied => PyPermissionError::new_err(message),
            K::IsADirectory => PyIsADirectoryError::new_err(message),
            _ => PyOSError::new_err(message),
        },
        auv_dgm::Error::Diverged { .. } => PyFloatingPointError::new_err(message),
        auv_dgm::Error::Interrupted { .. } => PyKeyboardInterrupt::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

/// `warnings.warn(message)` (a `UserWarning`).
fn warn(py: Python<'_>, message: &str) -> PyResult<()> {
    py.import("warnings")?.call_method1("warn", (message,))?;
    Ok(())
}

/// A Python object from JSON text (`json.loads`).
fn from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// A Python object from a serialisable value, through JSON.
fn to_python<'py>(py: Python<'py>, value: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| PyValueError::new_err(format!("cannot serialise the result: {e}")))?;
    from_json(py, &text)
}

/// A preset field's name (`"swirl"`, `"current"`, `"constant"`, `"none"`).
fn disturbance_name(name: &str) -> PyResult<DisturbanceName> {
    serde_json::from_value(serde_json::Value::String(name.to_string())).map_err(|_| {
        PyValueError::new_err(format!(
            "invalid disturbance: `{name}` is not one of `swirl`, `current`, `constant`, `none`"
        ))
    })
}

/// A preset's name (`"quick"`, `"best"`, `"paper"`, `"min-time"` or `"min_time"`,
/// `"surrogate"`), as the command line spells it.
fn preset_name(name: &str) -> PyResult<Preset> {
    Preset::named(&name.replace('_', "-")).ok_or_else(|| {
        PyValueError::new_err(format!(
            "invalid preset: `{name}` is not one of `quick`, `best`, `paper`, `min-time`, `surrogate`"
        ))
    })
}

/// `(N, 4)` float64 states, read in place when C-contiguous, checked to be finite and within
/// the command line's bound when `checked`.
enum States<'a> {
    Borrowed(&'a [State]),
    Owned(Vec<State>),
}

impl States<'_> {
    fn as_slice(&self) -> &[State] {
        match self {
            States::Borrowed(s) => s,
            States::Owned(v) => v,
        }
    }
}

/// The states of a `(N, 4)` array, or of an `(N, 2)` array of positions (velocities 0: a
/// kinematic vehicle's states, or a dynamic vehicle at rest).
fn states_of<'a>(array: &'a PyReadonlyArray2<'_, f64>, name: &str) -> PyResult<States<'a>> {
    let shape = array.shape();
    if shape[1] == 2 {
        return Ok(States::Owned(
            array
                .as_array()
                .rows()
                .into_iter()
                .map(|r| [r[0], r[1], 0.0, 0.0])
                .collect(),
        ));
    }
    if shape[1] != 4 {
        return Err(PyValueError::new_err(format!(
            "{name}: expected shape (N, 4) with columns x, y, vx, vy (or (N, 2): x, y); got ({}, {})",
            shape[0], shape[1]
        )));
    }
    // `as_slice` also accepts Fortran order, which is contiguous but column-major.
    let c_order = array
        .is_c_contiguous()
        .then(|| array.as_slice().ok())
        .flatten();
    Ok(match c_order {
        Some(flat) => States::Borrowed(flat.as_chunks::<4>().0),
        None => States::Owned(
            array
                .as_array()
                .rows()
                .into_iter()
                .map(|r| [r[0], r[1], r[2], r[3]])
                .collect(),
        ),
    })
}

/// Refuses non-finite states and states beyond the command line's bound, naming the row.
fn check_finite(states: &[State], name: &str) -> PyResult<()> {
    if states.is_empty() {
        return Err(PyValueError::new_err(format!(
            "{name}: no states (expected shape (N, 4) with N >= 1)"
        )));
    }
    if states.len() > auv_dgm::config::MAX_POINTS {
        return Err(PyValueError::new_err(format!(
            "{name}: {} states, more than the {} allowed",
            states.len(),
            auv_dgm::config::MAX_POINTS
        )));
    }
    for (i, s) in states.iter().enumerate() {
        if let Some(k) = s
            .iter()
            .position(|v| !(v.is_finite() && v.abs() <= MAX_STATE_MAGNITUDE))
        {
            return Err(PyValueError::new_err(format!(
                "{name}[{i}, {k}] ({}): `{}` is not a finite number within ±{MAX_STATE_MAGNITUDE:e} (m, m/s)",
                ["x", "y", "vx", "vy"][k],
                s[k]
            )));
        }
    }
    Ok(())
}

/// One state from a sequence of four numbers.
fn state_of(state: &PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<State> {
    let v = state.as_array();
    if v.len() != 4 {
        return Err(PyValueError::new_err(format!(
            "state: expected four numbers x, y, vx, vy; got {}",
            v.len()
        )));
    }
    let s = [v[0], v[1], v[2], v[3]];
    check_finite(&[s], "state")?;
    Ok(s)
}

/// Times: one float for all states, or one per state.
fn times_of(t: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    if let Ok(v) = t.extract::<f64>() {
        return Ok(vec![v]);
    }
    let arr: PyArrayLike1<'_, f64, AllowTypeChange> = t.extract().map_err(|_| {
        PyValueError::new_err("t: expected a float or an array of shape (N,), one time per state")
    })?;
    let v = arr.as_array();
    if v.len() != n {
        return Err(PyValueError::new_err(format!(
            "t: {} times for {n} states (give one float, or one time per state)",
            v.len()
        )));
    }
    Ok(v.iter().copied().collect())
}

/// A trained value network with the problem it was trained on: its feedback control, value
/// and gradient, and closed-loop trajectories. Made by `auv_dgm.load` or `auv_dgm.train`.
#[pyclass(name = "Model", module = "auv_dgm", frozen)]
struct Model {
    inner: Arc<LoadedModel>,
    path: PathBuf,
    /// The moved forecast file it was loaded with, if any (used again when it is reopened in
    /// another field).
    current_file: Option<PathBuf>,
}

impl Model {
    fn open(
        path: &Path,
        disturbance: Option<DisturbanceName>,
        current_file: Option<&Path>,
    ) -> PyResult<Model> {
        let inner = load_model_with(path, disturbance, current_file).map_err(py_err)?;
        Ok(Model {
            inner: Arc::new(inner),
            path: path.to_path_buf(),
            current_file: current_file.map(Path::to_path_buf),
        })
    }

    /// The model as loaded, or loaded again in the preset field `disturbance`.
    fn in_field(&self, disturbance: Option<&str>) -> PyResult<Arc<LoadedModel>> {
        match disturbance {
            None => Ok(self.inner.clone()),
            Some(d) => Ok(Model::open(
                &self.path,
                Some(disturbance_name(d)?),
                self.current_file.as_deref(),
            )?
            .inner),
        }
    }

    /// `(V, dV/dX)` at every state, each at its time (or all at one).
    fn query(&self, py: Python<'_>, t: &Bound<'_, PyAny>, states: &[State]) -> PyResult<Query> {
        let times = times_of(t, states.len())?;
        let policy = &self.inner.policy;
        Ok(py.detach(|| policy.values_and_gradients(states, &times)))
    }
}

type Query = Vec<(f64, [f64; 5])>;

/// `(V, dV/dX)` as arrays of shapes (N,) and (N, 5).
type ValueAndGradient<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// The trajectory of a plan as a dict of arrays (the columns of `plan --csv`).
fn plan_dict<'py>(py: Python<'py>, p: &Plan, policy: &str) -> PyResult<Bound<'py, PyDict>> {
    let k = p.trajectory.states.len();
    let d = PyDict::new(py);
    d.set_item("policy", policy)?;
    d.set_item("time", PyArray1::from_slice(py, &p.times[..k]))?;
    let flat: Vec<f64> = p.trajectory.states.iter().flatten().copied().collect();
    let states = Array2::from_shape_vec((k, 4), flat)
        .map_err(|e| PyValueError::new_err(format!("trajectory shape: {e}")))?;
    d.set_item("state", states.into_pyarray(py))?;
    let mut controls = p.trajectory.controls.clone();
    controls.resize(k, f64::NAN);
    d.set_item("control", controls.into_pyarray(py))?;
    let distance: Vec<f64> = p
        .trajectory
        .states
        .iter()
        .map(|s| distance_to(s, p.target))
        .collect();
    d.set_item("distance", distance.into_pyarray(py))?;
    d.set_item("cost_so_far", PyArray1::from_slice(py, &p.cost_so_far))?;
    d.set_item("surrogate_cost", p.surrogate_cost)?;
    d.set_item("reach_time", p.reach_time)?;
    d.set_item(
        "collision_time",
        p.trajectory.collision.map(|c| p.times[c + 1]),
    )?;
    d.set_item("target", p.target)?;
    d.set_item("radius", p.radius)?;
    d.set_item("horizon", p.horizon)?;
    d.set_item("summary", p.summary())?;
    Ok(d)
}

#[pymethods]
impl Model {
    /// The model file.
    #[getter]
    fn path(&self) -> String {
        self.path.display().to_string()
    }

    /// The configuration it was trained on, as a dict (the `config.toml` of its run), or None
    /// for a file without our metadata (the authors' networks).
    #[getter]
    fn problem<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        self.inner
            .config
            .as_ref()
            .map(|c| to_python(py, c))
            .transpose()
    }

    /// The problem it is run on (target, radius, horizon, time step, vehicle, field,
    /// obstacles), as a dict: its own, with the field given to `load` if any.
    #[getter]
    fn protocol<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.inner.protocol;
        let d = PyDict::new(py);
        d.set_item("target", p.target)?;
        d.set_item("radius", p.radius)?;
        d.set_item("horizon", p.grid.horizon)?;
        d.set_item("time_step", p.grid.dt)?;
        d.set_item("cost", to_python(py, &p.cost)?)?;
        d.set_item("thrust", p.dynamics.thrust)?;
        d.set_item("friction", p.dynamics.friction)?;
        d.set_item("vehicle", to_python(py, &p.dynamics.kind)?)?;
        d.set_item("disturbance", to_python(py, &p.dynamics.disturbance)?)?;
        d.set_item("obstacles", to_python(py, &p.obstacles)?)?;
        Ok(d)
    }

    /// The warning of `load` (a field other than the one it was trained for), or None.
    #[getter]
    fn warning(&self) -> Option<String> {
        self.inner.warning.clone()
    }

    /// The DGM control `theta = atan2(-dV/dvy, -dV/dvx)` (the paper's eq. (15); within the model's
    /// `problem.capture_radius` of the target, the heading straight for it; where the heading,
    /// held for the model's `problem.guard_lookahead`, would run into land or an obstacle, the
    /// clear heading whose path ends nearest the target through the water) at each state:
    /// `t` a float or shape (N,), `states` shape (N, 4) (x, y, vx, vy); returns shape (N,),
    /// radians. The same control as `plan` and `Model.rollout` (the f64 query path). With
    /// `fast=True` (one time `t` only), the f32 engine with the states on the SIMD lanes:
    /// several times the throughput, angles within about 1e-5 rad of the f64 ones.
    #[pyo3(signature = (t, states, fast = false))]
    fn control<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        states: PyArrayLike2<'py, f64, AllowTypeChange>,
        fast: bool,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = states_of(&states, "states")?;
        let s = s.as_slice();
        if let Ok(time) = t.extract::<f64>() {
            let policy = &self.inner.policy;
            let out = py.detach(|| controls(policy, s, time, fast));
            return Ok(out.into_pyarray(py));
        }
        if fast {
            return Err(PyValueError::new_err(
                "fast=True takes one time t (a float) for all states",
            ));
        }
        let times = times_of(t, s.len())?;
        let policy = &self.inner.policy;
        let out = py.detach(|| {
            let j = policy.control_pair();
            let mut out: Vec<f64> = policy
                .values_and_gradients(s, &times)
                .iter()
                .map(|(_, g)| optimal_control(g[j], g[j + 1]))
                .collect();
            policy.guide(s, &times, &mut out);
            out
        });
        Ok(out.into_pyarray(py))
    }

    /// The value `V(t, s)` at each state (`t` a float or shape (N,), `states` shape (N, 4));
    /// returns shape (N,), in the problem's units (seconds of running cost).
    fn value<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        states: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = states_of(&states, "states")?;
        let q = self.query(py, t, s.as_slice())?;
        Ok(q.iter()
            .map(|(v, _)| *v)
            .collect::<Vec<f64>>()
            .into_pyarray(py))
    }

    /// The value and its exact gradient: shapes (N,) and (N, 5), the gradient in the input
    /// order t, x, y, vx, vy (problem units).
    fn value_and_gradient<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        states: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<ValueAndGradient<'py>> {
        let s = states_of(&states, "states")?;
        let q = self.query(py, t, s.as_slice())?;
        let n = q.len();
        let values: Vec<f64> = q.iter().map(|(v, _)| *v).collect();
        let flat: Vec<f64> = q.iter().flat_map(|(_, g)| *g).collect();
        let grads = Array2::from_shape_vec((n, 5), flat)
            .map_err(|e| PyValueError::new_err(format!("gradient shape: {e}")))?;
        Ok((values.into_pyarray(py), grads.into_pyarray(py)))
    }

    /// The closed-loop trajectory of the DGM controller from `state` (x, y, vx, vy) on the
    /// model's problem, as `plan` gives it: a dict with arrays `time` (K,), `state` (K, 4),
    /// `control` (K,; NaN at the last node), `distance`, `cost_so_far` (trapezoid running
    /// sum), and `surrogate_cost` (Simpson), `reach_time` (None if not reached),
    /// `collision_time` (None without a collision), `target`, `radius`, `horizon`, `summary`.
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        state: PyArrayLike1<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let s0 = state_of(&state)?;
        let m = &self.inner;
        check_outside_obstacles(&m.protocol, &s0)?;
        let p = py.detach(|| plan(&s0, &m.protocol, &m.policy));
        plan_dict(py, &p, m.policy.name())
    }

    /// Seconds of each of `repeats` runs of the same batch of controls inside Rust (no Python
    /// in the loop): the reference for the bindings' speed (`python/examples/bench_control.py`).
    #[pyo3(signature = (t, states, repeats = 10, fast = false))]
    fn _time_control<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        states: PyArrayLike2<'py, f64, AllowTypeChange>,
        repeats: usize,
        fast: bool,
    ) -> PyResult<Vec<f64>> {
        let s = states_of(&states, "states")?;
        let s = s.as_slice();
        let policy = &self.inner.policy;
        Ok(py.detach(|| {
            (0..repeats)
                .map(|_| {
                    let start = std::time::Instant::now();
                    std::hint::black_box(controls(policy, s, t, fast));
                    start.elapsed().as_secs_f64()
                })
                .collect()
        }))
    }

    fn __repr__(&self) -> String {
        let p = &self.inner.protocol;
        format!(
            "auv_dgm.Model('{}', target={:?}, radius={}, horizon={}, {} obstacles)",
            self.path.display(),
            p.target,
            p.radius,
            p.grid.horizon,
            p.obstacles.len()
        )
    }
}

/// The controls of `policy` at one time: the f64 query path (`plan`'s), or with `fast` the
/// f32 lane engine ([`DgmPolicy::controls_fast`]).
fn controls(policy: &DgmPolicy, states: &[State], time: f64, fast: bool) -> Vec<f64> {
    if fast {
        policy.controls_fast(states, time)
    } else {
        let mut out = vec![0.0; states.len()];
        policy.controls(states, time, &mut out);
        out
    }
}

/// Refuses a start inside an obstacle, as `plan` does.
fn check_outside_obstacles(protocol: &Protocol, s0: &State) -> PyResult<()> {
    match auv_dgm::model::obstacle::containing(&protocol.obstacles, [s0[0], s0[1]]) {
        Some(i) => Err(PyValueError::new_err(format!(
            "state {s0:?}: the position lies inside obstacle {i} of the model's problem (problem.obstacles[{i}])"
        ))),
        None => Ok(()),
    }
}

/// Loads a model file (ours or the authors'). `disturbance` (`"swirl"`, `"current"`,
/// `"constant"`, `"none"`) replaces the field it is run in; it is needed for files whose
/// metadata names none (the authors'). `current_file`: for a model trained in a gridded
/// field, its forecast file moved (the same data). As `--model`, `--disturbance` and
/// `--current-file` on the command line.
#[pyfunction]
#[pyo3(signature = (path, disturbance = None, current_file = None))]
fn load(
    py: Python<'_>,
    path: PathBuf,
    disturbance: Option<&str>,
    current_file: Option<PathBuf>,
) -> PyResult<Model> {
    let d = disturbance.map(disturbance_name).transpose()?;
    let m = Model::open(&path, d, current_file.as_deref())?;
    if let Some(w) = &m.inner.warning {
        warn(py, w)?;
    }
    Ok(m)
}

/// The protocol of `model` (if given, with `disturbance` replacing its field) or of the
/// paper's problem in the preset field `disturbance`.
fn protocol_of(model: Option<&Model>, disturbance: Option<&str>) -> PyResult<Protocol> {
    match (model, disturbance) {
        (Some(m), d) => Ok(m.in_field(d)?.protocol.clone()),
        (None, Some(d)) => Ok(Protocol::paper(Dynamics::new(Disturbance::preset(
            disturbance_name(d)?,
        )))),
        (None, None) => Err(PyValueError::new_err(
            "give a model (its problem) or a disturbance (the paper's problem in that field)",
        )),
    }
}

/// The baseline's trajectory ("accelerate towards the target", the paper's eq. (17)) from
/// `state` on the problem of `model`, or on the paper's problem in the field `disturbance`:
/// the dict of `Model.rollout`.
#[pyfunction]
#[pyo3(signature = (state, model = None, disturbance = None))]
fn baseline_rollout<'py>(
    py: Python<'py>,
    state: PyArrayLike1<'py, f64, AllowTypeChange>,
    model: Option<PyRef<'py, Model>>,
    disturbance: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let s0 = state_of(&state)?;
    let protocol = protocol_of(model.as_deref(), disturbance)?;
    check_outside_obstacles(&protocol, &s0)?;
    let baseline = protocol.baseline();
    let p = py.detach(|| plan(&s0, &protocol, &baseline));
    plan_dict(py, &p, baseline.name())
}

/// Refuses non-finite states and states inside an obstacle of `protocol` (the rows named),
/// as `evaluate` and `optimal` do.
fn check_states(states: &[State], protocol: &Protocol) -> PyResult<()> {
    check_finite(states, "states")?;
    let rows: Vec<usize> = (0..states.len()).collect();
    protocol
        .check_initial_states(states, &rows, Path::new("states (rows from 0)"))
        .map_err(py_err)
}

/// Evaluates `model` in closed loop against the baseline from each state (shape (N, 4)):
/// the paper's Tables 1 and 2, as `auv-dgm evaluate`. With `optimal`, also the true optimum
/// of both problems and the gaps to it (`evaluate --optimal`; minutes for many states).
/// Returns a dict with the shape of `evaluate`'s JSON.
#[pyfunction]
#[pyo3(signature = (model, states, optimal = false))]
fn evaluate<'py>(
    py: Python<'py>,
    model: PyRef<'py, Model>,
    states: PyArrayLike2<'py, f64, AllowTypeChange>,
    optimal: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let s = states_of(&states, "states")?;
    let s = s.as_slice();
    let m = &model.inner;
    check_states(s, &m.protocol)?;
    if let Some(w) = outside_domain_warning(s, m.config.as_ref(), "states") {
        warn(py, &w)?;
    }
    let ev = py.detach(|| {
        let run = auv_dgm::control::evaluate::evaluate(s, &m.protocol, &m.policy);
        if optimal {
            add_optimum(&run, s, &m.protocol, &[], false).0
        } else {
            run.evaluation
        }
    });
    for w in ev.summary().1 {
        warn(py, &w)?;
    }
    to_python(py, &ev)
}

/// The true optimum of both problems (surrogate cost and minimum time) from each state
/// (shape (N, 4)), by direct optimisation of the whole control sequence, as `auv-dgm
/// optimal`: on the problem of `model` (whose closed-loop controls are an extra warm start;
/// `disturbance` replaces its field) or on the paper's problem in the field `disturbance`.
/// Returns a dict with the shape of `optimal`'s JSON.
#[pyfunction]
#[pyo3(signature = (states, disturbance = None, model = None, progress = false))]
fn optimal<'py>(
    py: Python<'py>,
    states: PyArrayLike2<'py, f64, AllowTypeChange>,
    disturbance: Option<&str>,
    model: Option<PyRef<'py, Model>>,
    progress: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let s = states_of(&states, "states")?;
    let s = s.as_slice();
    let loaded = model
        .as_ref()
        .map(|m| m.in_field(disturbance))
        .transpose()?;
    let protocol = match &loaded {
        Some(m) => m.protocol.clone(),
        None => protocol_of(None, disturbance)?,
    };
    check_states(s, &protocol)?;
    let o = py.detach(|| {
        let refs: Vec<&dyn Policy> = loaded.iter().map(|m| &m.policy as &dyn Policy).collect();
        Optimum::from_states(&optimise(
            s,
            &protocol,
            &refs,
            &OptimiserSettings::default(),
            progress,
        ))
    });
    to_python(py, &o)
}

/// A configuration given as a path, a TOML string or a dict: its text and the name its
/// errors give.
fn config_text(py: Python<'_>, config: &Bound<'_, PyAny>) -> PyResult<(String, PathBuf)> {
    if config.is_instance_of::<PyDict>() {
        let json: String = py
            .import("json")?
            .call_method1("dumps", (config,))?
            .extract()?;
        let value: serde_json::Value = serde_json::from_str(&json)
            .map_err(|e| PyValueError::new_err(format!("config: {e}")))?;
        let text = toml::to_string(&value).map_err(|e| {
            PyValueError::new_err(format!(
                "config: the dict cannot be written as TOML ({e}); use numbers, strings, lists and dicts only (no None)"
            ))
        })?;
        return Ok((text, PathBuf::from("<config dict>")));
    }
    let as_text = if config.is_instance_of::<PyString>() {
        let s: String = config.extract()?;
        // TOML text has a newline or a `key = value`; a path is read as a file.
        (s.contains('\n') || s.contains('=')) && !Path::new(&s).is_file()
    } else {
        false
    };
    if as_text {
        return Ok((config.extract()?, PathBuf::from("<config string>")));
    }
    let path: PathBuf = config
        .extract()
        .map_err(|_| PyValueError::new_err("config: expected a path, a TOML string or a dict"))?;
    let text = std::fs::read_to_string(&path).map_err(|e| py_err(auv_dgm::Error::io(&path, e)))?;
    Ok((text, path))
}

/// Runs `job` on a thread of its own while the caller waits with the GIL released, checking
/// for Ctrl-C every 50 ms; on Ctrl-C raises `interrupt` and waits for the job to stop.
fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    interrupt: Arc<AtomicBool>,
    job: impl FnOnce() -> auv_dgm::Result<T> + Send + 'static,
) -> PyResult<T> {
    let handle = std::thread::spawn(job);
    loop {
        if handle.is_finished() {
            break;
        }
        py.detach(|| std::thread::sleep(std::time::Duration::from_millis(50)));
        if let Err(e) = py.check_signals() {
            interrupt.store(true, Ordering::Relaxed);
            let done = py.detach(|| handle.join());
            return match done {
                // The library's message says where the run is and how to resume it.
                Ok(Err(lib @ auv_dgm::Error::Interrupted { .. })) => Err(py_err(lib)),
                _ => Err(e),
            };
        }
    }
    match py.detach(|| handle.join()) {
        Ok(r) => r.map_err(py_err),
        Err(_) => Err(PyValueError::new_err(
            "the training thread panicked (a bug: please report it with the configuration)",
        )),
    }
}

/// Trains a DGM value network into the run directory `out` (model.safetensors,
/// checkpoint.safetensors, losses.csv, config.toml), as `auv-dgm train`: the `preset`
/// (`"quick"`, `"best"`, `"paper"`) in the field `disturbance`, with `config` laid over it
/// (a path, a TOML string or a dict, as `--config`), then `steps` and `seed`. `force`
/// replaces an existing run. Ctrl-C stops it with a checkpoint (`KeyboardInterrupt`); `resume`
/// continues it. Returns the trained model.
#[pyfunction]
#[pyo3(signature = (config, out, steps = None, seed = None, progress = true, *, preset = "quick", disturbance = "swirl", force = false))]
#[allow(clippy::too_many_arguments)]
fn train(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    out: PathBuf,
    steps: Option<u64>,
    seed: Option<u64>,
    progress: bool,
    preset: &str,
    disturbance: &str,
    force: bool,
) -> PyResult<Model> {
    let base = Config::preset(preset_name(preset)?, disturbance_name(disturbance)?);
    let file = config.map(|c| config_text(py, c)).transpose()?;
    let overrides = Overrides {
        steps,
        seed,
        ..Overrides::default()
    };
    let cfg = Config::assemble_text(
        &base,
        file.as_ref().map(|(t, p)| (t.as_str(), p.as_path())),
        overrides,
    )
    .map_err(py_err)?;
    if let Some((_, path)) = &file {
        RunDir { dir: out.clone() }
            .refuse_overwriting("config", path)
            .map_err(py_err)?;
    }
    let flag = Arc::new(AtomicBool::new(false));
    let options = RunOptions {
        progress,
        force,
        interrupt: Some(flag.clone()),
    };
    let dir = out.clone();
    interruptible(py, flag, move || train_to_dir(&cfg, &dir, options))?;
    Model::open(&RunDir { dir: out }.model(), None, None)
}

/// Continues the interrupted (or shorter) run in `out` from its checkpoint, as `auv-dgm train
/// --resume`; `steps` replaces its total. Returns the model.
#[pyfunction]
#[pyo3(signature = (out, steps = None, progress = true))]
fn resume(py: Python<'_>, out: PathBuf, steps: Option<u64>, progress: bool) -> PyResult<Model> {
    let flag = Arc::new(AtomicBool::new(false));
    let options = RunOptions {
        progress,
        force: false,
        interrupt: Some(flag.clone()),
    };
    let dir = out.clone();
    interruptible(py, flag, move || resume_dir(&dir, steps, None, options))?;
    Model::open(&RunDir { dir: out }.model(), None, None)
}

/// Initial states drawn as `auv-dgm sample-states` draws them: the paper's
/// (`x, y ~ U[-8, 8]` m, `vx, vy ~ U[-2, 2]` m/s), or with `config` (a path, TOML string or
/// dict) in that problem's units around its target and outside its obstacles; with
/// `distance = (lo, hi)` (m, needs `config`), in the ring at that distance from the target
/// (`--distance`). Shape (N, 4).
#[pyfunction]
#[pyo3(signature = (count, seed = 0, config = None, distance = None))]
fn sample_states<'py>(
    py: Python<'py>,
    count: usize,
    seed: u64,
    config: Option<&Bound<'py, PyAny>>,
    distance: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    if distance.is_some() && config.is_none() {
        return Err(PyValueError::new_err(
            "distance needs a config (the problem's target)",
        ));
    }
    if let Some((lo, hi)) = distance
        && !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi)
    {
        return Err(PyValueError::new_err(format!(
            "distance ({lo}, {hi}): expected 0 <= lo < hi (m)"
        )));
    }
    if !(1..=auv_dgm::config::MAX_POINTS).contains(&count) {
        return Err(PyValueError::new_err(format!(
            "count must be between 1 and {}, got {count}",
            auv_dgm::config::MAX_POINTS
        )));
    }
    let states = match config {
        Some(c) => {
            let (text, origin) = config_text(py, c)?;
            let cfg = Config::assemble_text(
                &Config::preset(Preset::Quick, DisturbanceName::None),
                Some((&text, &origin)),
                Overrides::default(),
            )
            .map_err(py_err)?;
            match distance {
                Some((lo, hi)) => {
                    let mut rng =
                        <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
                    auv_dgm::train::sampling::ring_states(&cfg, count, [lo, hi], &mut rng)
                        .map_err(py_err)?
                }
                None => {
                    auv_dgm::report::problem_initial_states(&cfg, count, seed).map_err(py_err)?
                }
            }
        }
        None => auv_dgm::report::paper_initial_states(count, seed),
    };
    let flat: Vec<f64> = states.iter().flatten().copied().collect();
    let a = Array2::from_shape_vec((count, 4), flat)
        .map_err(|e| PyValueError::new_err(format!("states shape: {e}")))?;
    Ok(a.into_pyarray(py))
}

/// Sets the number of worker threads of the engine (default: all cores). Only the first call
/// of a process takes effect, as `--threads` on the command line.
#[pyfunction]
fn set_threads(threads: usize) -> PyResult<()> {
    if !(1..=1024).contains(&threads) {
        return Err(PyValueError::new_err(format!(
            "threads must be between 1 and 1024, got {threads}"
        )));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .map_err(|e| PyValueError::new_err(format!("cannot set up {threads} threads: {e}")))
}

/// The native module.
#[pymodule]
fn _auv_dgm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Model>()?;
    m.add_function(wrap_pyfunction!(load, m)?)?;
    m.add_function(wrap_pyfunction!(baseline_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(optimal, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    m.add_function(wrap_pyfunction!(sample_states, m)?)?;
    m.add_function(wrap_pyfunction!(set_threads, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
