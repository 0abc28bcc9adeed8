//! `auv_dgm.evaluate`, `auv_dgm.optimal` and `auv_dgm.baseline_rollout`: the command line's
//! `evaluate`, `optimal` and the baseline's `plan`.

use crate::convert::*;
use crate::model::*;
use auv_dgm::control::optimal::{OptimiserSettings, Optimum, add_optimum, optimise};
use auv_dgm::control::plan::plan;
use auv_dgm::control::policy::Policy;
use auv_dgm::control::truth::{ScoredEvaluation, Truth, truth_results};
use auv_dgm::control::{protocol::Protocol, states_csv::outside_domain_warning};
use auv_dgm::model::disturbance::Disturbance;
use auv_dgm::model::vehicle::{Dynamics, State};
use numpy::{AllowTypeChange, PyArrayLike1, PyArrayLike2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};

/// The protocol of `model` (if given, with `disturbance` replacing its field) or of the
/// paper's problem in the preset field `disturbance`.
pub(crate) fn protocol_of(model: Option<&Model>, disturbance: Option<&str>) -> PyResult<Protocol> {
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
pub(crate) fn baseline_rollout<'py>(
    py: Python<'py>,
    state: PyArrayLike1<'py, f64, AllowTypeChange>,
    model: Option<PyRef<'py, Model>>,
    disturbance: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let s0 = state_of(&state)?;
    let protocol = protocol_of(model.as_deref(), disturbance)?;
    check_start(&protocol, &s0)?;
    let baseline = protocol.baseline();
    let p = py.detach(|| plan(&s0, &protocol, &baseline));
    plan_dict(py, &p, baseline.name())
}

/// Refuses non-finite states and states inside an obstacle of `protocol` (the rows named),
/// as `evaluate` and `optimal` do.
pub(crate) fn check_states(states: &[State], protocol: &Protocol) -> PyResult<()> {
    check_finite(states, "states")?;
    let rows: Vec<usize> = (0..states.len()).collect();
    protocol
        .check_initial_states(states, &rows, Path::new("states (rows from 0)"))
        .map_err(py_err)
}

/// Evaluates `model` in closed loop against the baseline from each state (shape (N, 4)):
/// the paper's Tables 1 and 2, as `auv-dgm evaluate`. With `optimal`, also the true optimum
/// of both problems and the gaps to it (`evaluate --optimal`; minutes for many states). With
/// `truth` (a forecast file, as `--truth`), the vehicle sails in that field while the
/// controller keeps its forecast: scores, baseline and optimum are the truth's, and the dict's
/// `truth` holds the forecast's routes sailed open loop there. Returns a dict with the shape
/// of `evaluate`'s JSON.
#[pyfunction]
#[pyo3(signature = (model, states, optimal = false, truth = None))]
pub(crate) fn evaluate<'py>(
    py: Python<'py>,
    model: PyRef<'py, Model>,
    states: PyArrayLike2<'py, f64, AllowTypeChange>,
    optimal: bool,
    truth: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let s = states_of(&states, "states")?;
    let s = s.as_slice();
    let m = &model.inner;
    check_states(s, &m.protocol)?;
    if let Some(w) = outside_domain_warning(s, m.config.as_ref(), "states") {
        warn(py, &w)?;
    }
    let (truth, scored) = py
        .detach(|| Truth::scoring(truth.as_deref(), &m.protocol, s))
        .map_err(py_err)?;
    let (ev, truth_results) = py.detach(|| {
        let run = auv_dgm::control::evaluate::evaluate(s, &scored, &m.policy);
        let ev = if optimal {
            add_optimum(&run, s, &scored, &[], false).0
        } else {
            run.evaluation
        };
        let t = truth
            .as_ref()
            .map(|t| truth_results(s, &m.protocol, t, &m.policy, optimal, false));
        (ev, t)
    });
    for w in ev.summary().1 {
        warn(py, &w)?;
    }
    to_python(
        py,
        &ScoredEvaluation {
            evaluation: &ev,
            truth: truth_results.as_ref(),
        },
    )
}

/// Initial states read from a CSV file as `--initial-states` reads them (`x,y[,vx,vy]` in
/// metres, or `lon,lat[,vx,vy]` through the forecast's map of `model`), checked for the
/// problem of `model` (without one: metres, checked only as a file). Shape (N, 4).
#[pyfunction]
#[pyo3(signature = (path, model = None))]
pub(crate) fn read_states<'py>(
    py: Python<'py>,
    path: PathBuf,
    model: Option<PyRef<'py, Model>>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let states = match model.as_deref() {
        Some(m) => m.inner.protocol.read_initial_states(&path),
        None => auv_dgm::control::states_csv::read_initial_states(&path),
    }
    .map_err(py_err)?;
    states_array(py, &states)
}

/// The true optimum of both problems (surrogate cost and minimum time) from each state
/// (shape (N, 4)), by direct optimisation of the whole control sequence, as `auv-dgm
/// optimal`: on the problem of `model` (whose closed-loop controls are an extra warm start;
/// `disturbance` replaces its field) or on the paper's problem in the field `disturbance`.
/// Returns a dict with the shape of `optimal`'s JSON.
#[pyfunction]
#[pyo3(signature = (states, disturbance = None, model = None, progress = false))]
pub(crate) fn optimal<'py>(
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
