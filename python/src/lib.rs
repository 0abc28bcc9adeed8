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

mod convert;
mod evaluation;
mod model;
mod training;

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _auv_dgm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<model::Model>()?;
    m.add_function(wrap_pyfunction!(model::load, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation::baseline_rollout, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation::optimal, m)?)?;
    m.add_function(wrap_pyfunction!(evaluation::read_states, m)?)?;
    m.add_function(wrap_pyfunction!(training::train, m)?)?;
    m.add_function(wrap_pyfunction!(training::resume, m)?)?;
    m.add_function(wrap_pyfunction!(training::sample_states, m)?)?;
    m.add_function(wrap_pyfunction!(training::set_threads, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
