//! Between Python and the library: exceptions from library errors, warnings, JSON-shaped
//! results, names of fields and presets, and arrays of states and times read in place.

use auv_dgm::config::Preset;
use auv_dgm::control::plan::Plan;
use auv_dgm::model::disturbance::DisturbanceName;
use auv_dgm::model::vehicle::{State, distance_to};
use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArrayLike1};
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{
    PyFileNotFoundError, PyFloatingPointError, PyIsADirectoryError, PyKeyboardInterrupt, PyOSError,
    PyPermissionError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `target=`: `(x, y)` in metres, or text as `--target` takes it (`"X,Y"` or
/// `"lon=..,lat=.."`, the library's parser).
#[derive(FromPyObject)]
pub(crate) enum TargetArg {
    /// `(x, y)` (m).
    Pair([f64; 2]),
    /// `--target`'s text.
    Text(String),
}

impl TargetArg {
    /// The position it gives (longitude/latitude turned into metres later, by the model).
    pub(crate) fn position(self) -> PyResult<auv_dgm::model::gridded::Position> {
        match self {
            TargetArg::Pair(p) => Ok(auv_dgm::model::gridded::Position::Plane(p)),
            TargetArg::Text(t) => auv_dgm::control::states::parse_target(&t).map_err(py_err),
        }
    }
}

/// The position of an optional `target=`.
pub(crate) fn target_of(
    target: Option<TargetArg>,
) -> PyResult<Option<auv_dgm::model::gridded::Position>> {
    target.map(TargetArg::position).transpose()
}

/// The Python exception for a library error, with the command line's message.
pub(crate) fn py_err(e: auv_dgm::Error) -> PyErr {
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
pub(crate) fn warn(py: Python<'_>, message: &str) -> PyResult<()> {
    py.import("warnings")?.call_method1("warn", (message,))?;
    Ok(())
}

/// A Python object from JSON text (`json.loads`).
pub(crate) fn from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// A Python object from a serialisable value, through JSON.
pub(crate) fn to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| PyValueError::new_err(format!("cannot serialise the result: {e}")))?;
    from_json(py, &text)
}

/// A preset field's name (`"swirl"`, `"current"`, `"constant"`, `"none"`).
pub(crate) fn disturbance_name(name: &str) -> PyResult<DisturbanceName> {
    DisturbanceName::parse(name).map_err(py_err)
}

/// A preset's name (`"quick"`, `"best"`, `"paper"`, `"min-time"` or `"min_time"`,
/// `"surrogate"`), as the command line spells it.
pub(crate) fn preset_name(name: &str) -> PyResult<Preset> {
    Preset::parse(name).map_err(py_err)
}

/// `(N, 4)` float64 states, read in place when C-contiguous.
pub(crate) enum States<'a> {
    Borrowed(&'a [State]),
    Owned(Vec<State>),
}

impl States<'_> {
    pub(crate) fn as_slice(&self) -> &[State] {
        match self {
            States::Borrowed(s) => s,
            States::Owned(v) => v,
        }
    }
}

/// The states of a `(N, 4)` array, or of an `(N, 2)` array of positions (velocities 0: a
/// kinematic vehicle's states, or a dynamic vehicle at rest).
pub(crate) fn states_of<'a>(
    array: &'a PyReadonlyArray2<'_, f64>,
    name: &str,
) -> PyResult<States<'a>> {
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

/// Refuses empty, too many, or non-finite states (the command line's check), naming the row.
pub(crate) fn check_finite(states: &[State], name: &str) -> PyResult<()> {
    auv_dgm::control::states::check_finite(states, name).map_err(py_err)
}

/// Refuses query states that are not finite (none at all is an empty answer).
pub(crate) fn check_query(states: &[State]) -> PyResult<()> {
    auv_dgm::control::states::check_query(states, "states").map_err(py_err)
}

/// One state from a sequence of four numbers.
pub(crate) fn state_of(state: &PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<State> {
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
pub(crate) fn times_of(t: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    if let Ok(v) = t.extract::<f64>() {
        auv_dgm::control::states::check_times(&[v], "t").map_err(py_err)?;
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
    let times: Vec<f64> = v.iter().copied().collect();
    auv_dgm::control::states::check_times(&times, "t").map_err(py_err)?;
    Ok(times)
}

/// The trajectory of a plan as a dict of arrays (the columns of `plan --csv`).
pub(crate) fn plan_dict<'py>(
    py: Python<'py>,
    p: &Plan,
    policy: &str,
) -> PyResult<Bound<'py, PyDict>> {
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

/// States as a numpy array of shape (N, 4).
pub(crate) fn states_array<'py>(
    py: Python<'py>,
    states: &[State],
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let flat: Vec<f64> = states.iter().flatten().copied().collect();
    let a = Array2::from_shape_vec((states.len(), 4), flat)
        .map_err(|e| PyValueError::new_err(format!("states shape: {e}")))?;
    Ok(a.into_pyarray(py))
}
