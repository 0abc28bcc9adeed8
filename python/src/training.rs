//! `auv_dgm.train`, `auv_dgm.resume` (Ctrl-C stops a run with a checkpoint),
//! `auv_dgm.sample_states` and `auv_dgm.set_threads`.

use crate::convert::*;
use crate::model::*;
use auv_dgm::config::{Config, Overrides};
use auv_dgm::train::{RunDir, RunOptions, resume_dir, train_to_dir};
use numpy::PyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// A configuration given as a path, a TOML string or a dict: its text and the name its
/// errors give.
pub(crate) fn config_text(
    py: Python<'_>,
    config: &Bound<'_, PyAny>,
) -> PyResult<(String, PathBuf)> {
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
pub(crate) fn interruptible<T: Send + 'static>(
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
/// replaces an existing run. `init` (a model file of the same network shape) starts from its
/// weights on the preset's fine-tuning schedule, as `--init`. Ctrl-C stops it with a
/// checkpoint (`KeyboardInterrupt`); `resume` continues it. Returns the trained model; a
/// mission conditioned on the target (`problem.target_region`) needs `target=(x, y)` (m), the
/// target the returned model steers for (checked before training).
#[pyfunction]
#[pyo3(signature = (config, out, steps = None, seed = None, progress = true, *, preset = "quick", disturbance = "swirl", force = false, init = None, target = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn train(
    py: Python<'_>,
    config: Option<&Bound<'_, PyAny>>,
    out: PathBuf,
    steps: Option<u64>,
    seed: Option<u64>,
    progress: bool,
    preset: &str,
    disturbance: &str,
    force: bool,
    init: Option<PathBuf>,
    target: Option<TargetArg>,
) -> PyResult<Model> {
    let mut base = Config::preset(preset_name(preset)?, disturbance_name(disturbance)?);
    if init.is_some() {
        base.training = base.training.fine_tuning();
    }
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
    // A bad target is refused before minutes of training.
    let target = target_of(target)?;
    cfg.with_target(target).map_err(py_err)?;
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
        init,
    };
    let dir = out.clone();
    interruptible(py, flag, move || train_to_dir(&cfg, &dir, options))?;
    Model::open(&RunDir { dir: out }.model(), None, None, target)
}

/// Continues the interrupted (or shorter) run in `out` from its checkpoint, as `auv-dgm train
/// --resume`; `steps` replaces its total. Returns the model (steering for `target`, as
/// `train` takes it, for a network conditioned on the target).
#[pyfunction]
#[pyo3(signature = (out, steps = None, progress = true, target = None))]
pub(crate) fn resume(
    py: Python<'_>,
    out: PathBuf,
    steps: Option<u64>,
    progress: bool,
    target: Option<TargetArg>,
) -> PyResult<Model> {
    let target = target_of(target)?;
    let flag = Arc::new(AtomicBool::new(false));
    let options = RunOptions {
        progress,
        force: false,
        interrupt: Some(flag.clone()),
        init: None,
    };
    let dir = out.clone();
    interruptible(py, flag, move || resume_dir(&dir, steps, None, options))?;
    Model::open(&RunDir { dir: out }.model(), None, None, target)
}

/// Initial states drawn as `auv-dgm sample-states` draws them: the paper's
/// (`x, y ~ U[-8, 8]` m, `vx, vy ~ U[-2, 2]` m/s), or with `config` (a path, TOML string or
/// dict) in that problem's units around its target and outside its obstacles; with
/// `distance = (lo, hi)` (m, needs `config`), in the ring at that distance from the target
/// (`--distance`); `target=(x, y)` (m): the target of a mission conditioned on it (`--target`).
/// Shape (N, 4).
#[pyfunction]
#[pyo3(signature = (count, seed = 0, config = None, distance = None, target = None))]
pub(crate) fn sample_states<'py>(
    py: Python<'py>,
    count: usize,
    seed: u64,
    config: Option<&Bound<'py, PyAny>>,
    distance: Option<(f64, f64)>,
    target: Option<TargetArg>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    use auv_dgm::control::states::{StateDraw, check_count, draw_config, sample_states as draw};
    check_count(count, "count").map_err(py_err)?;
    let config = match config {
        Some(c) => {
            let (text, origin) = config_text(py, c)?;
            let config = draw_config(&text, &origin).map_err(py_err)?;
            Some(config.with_target(target_of(target)?).map_err(py_err)?)
        }
        None if target.is_some() => {
            return Err(PyValueError::new_err(
                "target needs a config (a mission conditioned on the target)",
            ));
        }
        None => None,
    };
    let how = match (&config, distance) {
        (Some(c), Some((lo, hi))) => StateDraw::Ring(c, [lo, hi]),
        (Some(c), None) => StateDraw::Problem(c),
        (None, None) => StateDraw::Paper,
        (None, Some(_)) => {
            return Err(PyValueError::new_err(
                "distance needs a config (the problem's target)",
            ));
        }
    };
    let states = draw(how, count, seed).map_err(py_err)?;
    states_array(py, &states)
}

/// Sets the number of worker threads of the engine (default: all cores). Only the first call
/// of a process takes effect, as `--threads` on the command line.
#[pyfunction]
pub(crate) fn set_threads(threads: usize) -> PyResult<()> {
    auv_dgm::commands::set_threads(threads).map_err(py_err)
}
