//! `auv_dgm.Model`: a trained network with its problem, its control, value and gradient,
//! and closed-loop trajectories; `auv_dgm.load`.

use crate::convert::*;
use auv_dgm::control::loaded::{LoadedModel, load_model_with};
use auv_dgm::control::plan::plan;
use auv_dgm::control::policy::{DgmPolicy, Memory, Policy};
use auv_dgm::control::protocol::Protocol;
use auv_dgm::control::truth::Truth;
use auv_dgm::model::disturbance::DisturbanceName;
use auv_dgm::model::gridded::Position;
use auv_dgm::model::problem::optimal_control;
use auv_dgm::model::vehicle::State;
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A trained value network with the problem it was trained on: its feedback control, value
/// and gradient, and closed-loop trajectories. Made by `auv_dgm.load` or `auv_dgm.train`.
#[pyclass(name = "Model", module = "auv_dgm", frozen)]
pub(crate) struct Model {
    pub(crate) inner: Arc<LoadedModel>,
    pub(crate) path: PathBuf,
    /// The moved forecast file it was loaded with, if any (used again when it is reopened in
    /// another field).
    pub(crate) current_file: Option<PathBuf>,
}

impl Model {
    pub(crate) fn open(
        path: &Path,
        disturbance: Option<DisturbanceName>,
        current_file: Option<&Path>,
        target: Option<Position>,
    ) -> PyResult<Model> {
        let inner = load_model_with(path, disturbance, current_file, target).map_err(py_err)?;
        Ok(Model {
            inner: Arc::new(inner),
            path: path.to_path_buf(),
            current_file: current_file.map(Path::to_path_buf),
        })
    }

    /// The model as loaded, or loaded again in the preset field `disturbance`.
    pub(crate) fn in_field(&self, disturbance: Option<&str>) -> PyResult<Arc<LoadedModel>> {
        match disturbance {
            None => Ok(self.inner.clone()),
            Some(d) => Ok(Model::open(
                &self.path,
                Some(disturbance_name(d)?),
                self.current_file.as_deref(),
                self.target().map(Position::Plane),
            )?
            .inner),
        }
    }

    /// The target of a network conditioned on it (the one it was loaded for), else None.
    fn target(&self) -> Option<[f64; 2]> {
        let conditioned = self.inner.config.as_ref()?.problem.target_region.is_some();
        conditioned.then_some(self.inner.protocol.target)
    }

    /// The model as loaded, or steering for `target` (a network conditioned on it).
    fn for_target(&self, target: Option<TargetArg>) -> PyResult<Arc<LoadedModel>> {
        let target = target_of(target)?
            .map(|p| match &self.inner.config {
                Some(c) => c.position_in_plane(p, "target"),
                None => p.in_plane(None, "target"),
            })
            .transpose()
            .map_err(py_err)?;
        match target {
            None => Ok(self.inner.clone()),
            Some(t) if self.target() == Some(t) => Ok(self.inner.clone()),
            Some(t) => Ok(Arc::new(self.inner.towards(t).map_err(py_err)?)),
        }
    }

    /// `(V, dV/dX)` at every state, each at its time (or all at one).
    pub(crate) fn query(
        &self,
        py: Python<'_>,
        t: &Bound<'_, PyAny>,
        states: &[State],
    ) -> PyResult<Query> {
        let times = times_of(t, states.len())?;
        let policy = &self.inner.policy;
        Ok(py.detach(|| policy.values_and_gradients(states, &times)))
    }
}

pub(crate) type Query = Vec<(f64, [f64; 5])>;

/// `(V, dV/dX)` as arrays of shapes (N,) and (N, 5).
pub(crate) type ValueAndGradient<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);
/// The controls and the guard's remembered deflections of `Model.control_remembering`.
pub(crate) type ControlsAndMemory<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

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
    /// `controller.capture_radius` of the target, the heading straight for it; where the heading,
    /// held for the model's `controller.guard_lookahead`, would run into land or an obstacle, the
    /// clear heading whose path ends nearest the target through the water; under the tracking
    /// law, `controller.law = "tracking"`, a dynamic vehicle's thrust that tracks the velocity
    /// the kinematic value's heading asks for) at each state:
    /// `t` a float or shape (N,), `states` shape (N, 4) (x, y, vx, vy); returns shape (N,),
    /// radians. The same control as `plan` and `Model.rollout` (the f64 query path). With
    /// `fast=True` (one time `t` only), the f32 engine with the states on the SIMD lanes:
    /// several times the throughput, angles within about 1e-5 rad of the f64 ones.
    /// A network conditioned on the target (trained with `problem.target_region`) takes
    /// `target=(x, y)` (m; default: the one given to `load`), as `--target` does.
    #[pyo3(signature = (t, states, fast = false, target = None))]
    fn control<'py>(
        &self,
        py: Python<'py>,
        t: &Bound<'py, PyAny>,
        states: PyArrayLike2<'py, f64, AllowTypeChange>,
        fast: bool,
        target: Option<TargetArg>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let s = states_of(&states, "states")?;
        let s = s.as_slice();
        check_query(s)?;
        let model = self.for_target(target)?;
        if let Ok(time) = t.extract::<f64>() {
            auv_dgm::control::states::check_times(&[time], "t").map_err(py_err)?;
            let policy = &model.policy;
            let out = py.detach(|| controls(policy, s, time, fast));
            return Ok(out.into_pyarray(py));
        }
        if fast {
            return Err(PyValueError::new_err(
                "fast=True takes one time t (a float) for all states",
            ));
        }
        let times = times_of(t, s.len())?;
        let policy = &model.policy;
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

    /// The control of vehicles that carry the obstacle guard's memory from step to step, as
    /// `rollout` and `plan` steer them: at one time `t` for `states` (shape (N, 4) or (N, 2)),
    /// `deflected` (shape (N,)) the heading the guard put in place of each vehicle's proposal
    /// at its last step (NaN: none; omitted: none for any). Returns `(controls, deflected)`,
    /// the second to pass to the next call. Where the guard deflects a vehicle, a proposal
    /// that turns back into the deflection is not taken (docs/currents.md).
    #[pyo3(signature = (t, states, deflected = None))]
    fn control_remembering<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        states: PyArrayLike2<'py, f64, AllowTypeChange>,
        deflected: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    ) -> PyResult<ControlsAndMemory<'py>> {
        let s = states_of(&states, "states")?;
        let s = s.as_slice();
        check_query(s)?;
        auv_dgm::control::states::check_times(&[t], "t").map_err(py_err)?;
        let mut memory = vec![Memory::default(); s.len()];
        if let Some(d) = deflected {
            let d = d.as_array();
            if d.len() != s.len() {
                return Err(PyValueError::new_err(format!(
                    "deflected: {} headings for {} states (one per state, NaN for none)",
                    d.len(),
                    s.len()
                )));
            }
            for (m, &h) in memory.iter_mut().zip(d.iter()) {
                m.deflected = h.is_finite().then_some(h);
            }
        }
        let policy = &self.inner.policy;
        let out = py.detach(|| {
            let mut out = vec![0.0; s.len()];
            policy.controls_with(s, t, &mut memory, &mut out);
            out
        });
        let kept: Vec<f64> = memory
            .iter()
            .map(|m| m.deflected.unwrap_or(f64::NAN))
            .collect();
        Ok((out.into_pyarray(py), kept.into_pyarray(py)))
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
        check_query(s.as_slice())?;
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
        check_query(s.as_slice())?;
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
    /// With `truth` (a forecast file, as `--truth`), the vehicle sails in that field while the
    /// controller keeps its forecast.
    #[pyo3(signature = (state, truth = None))]
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        state: PyArrayLike1<'py, f64, AllowTypeChange>,
        truth: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let s0 = state_of(&state)?;
        let m = &self.inner;
        check_start(&m.protocol, &s0)?;
        let p = py
            .detach(|| {
                let (_, sailed) = Truth::scoring(truth.as_deref(), &m.protocol, &[s0])?;
                Ok::<_, auv_dgm::Error>(plan(&s0, &sailed, &m.policy))
            })
            .map_err(py_err)?;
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
pub(crate) fn controls(policy: &DgmPolicy, states: &[State], time: f64, fast: bool) -> Vec<f64> {
    if fast {
        policy.controls_fast(states, time)
    } else {
        let mut out = vec![0.0; states.len()];
        policy.controls(states, time, &mut out);
        out
    }
}

/// Refuses a start that is not finite, lies inside an obstacle, or moves a kinematic
/// vehicle, as `plan` does.
pub(crate) fn check_start(protocol: &Protocol, s0: &State) -> PyResult<()> {
    auv_dgm::control::states::check_start(s0, protocol, &format!("state {s0:?}")).map_err(py_err)
}

/// Loads a model file (ours or the authors'). `disturbance` (`"swirl"`, `"current"`,
/// `"constant"`, `"none"`) replaces the field it is run in; it is needed for files whose
/// metadata names none (the authors'). `current_file`: for a model trained in a gridded
/// field, its forecast file moved (the same data). As `--model`, `--disturbance` and
/// `--current-file` on the command line. `target=(x, y)` (m): the target a network conditioned
/// on it steers for (required for one, refused for a network of one target), as `--target`.
#[pyfunction]
#[pyo3(signature = (path, disturbance = None, current_file = None, target = None))]
pub(crate) fn load(
    py: Python<'_>,
    path: PathBuf,
    disturbance: Option<&str>,
    current_file: Option<PathBuf>,
    target: Option<TargetArg>,
) -> PyResult<Model> {
    let d = disturbance.map(disturbance_name).transpose()?;
    let m = Model::open(&path, d, current_file.as_deref(), target_of(target)?)?;
    if let Some(w) = &m.inner.warning {
        warn(py, w)?;
    }
    Ok(m)
}
