"""The Python bindings give the command line's answers, check their inputs, raise Python
exceptions with the command line's messages, release the GIL and can be interrupted."""

import _thread
import csv
import json
import re
import threading
import time

import numpy as np
import pytest

import auv_dgm

SWIRL = "models/best_swirl.safetensors"
CONSTANT = "models/best_constant.safetensors"


@pytest.fixture(scope="module")
def swirl(repo):
    return auv_dgm.load(repo / SWIRL)


def read_states(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[k]) for k in ("x", "y", "vx", "vy")] for r in rows])


def test_rollout_and_control_are_plans(repo, swirl, run_cli, tmp_path):
    """`Model.rollout` is `plan --csv` (every printed digit), and `Model.control` at the
    trajectory's states and times is the control the rollout applied, bit for bit."""
    out = tmp_path / "plan.csv"
    run_cli("plan", "--model", str(repo / SWIRL), "--from", "-4,3,0.5,0", "--csv", str(out))
    with open(out) as f:
        rows = list(csv.DictReader(f))
    r = swirl.rollout([-4.0, 3.0, 0.5, 0.0])
    assert len(rows) == len(r["time"]) == r["state"].shape[0] == 1001
    for k, row in enumerate(rows):
        assert row["t"] == f"{r['time'][k]:.10f}"
        for j, name in enumerate(("x", "y", "vx", "vy")):
            assert row[name] == f"{r['state'][k, j]:.6f}", (k, name)
        assert row["distance"] == f"{r['distance'][k]:.6f}"
        assert row["cost_so_far"] == f"{r['cost_so_far'][k]:.6f}"
        if k + 1 < len(rows):
            assert row["theta"] == f"{r['control'][k]:.6f}"
        else:
            assert row["theta"] == "" and np.isnan(r["control"][k])
    for k in (0, 1, 250, 999):
        u = swirl.control(r["time"][k], r["state"][k : k + 1])
        assert u[0] == r["control"][k]
    # Per-state times: the same controls as one call per time.
    ks = np.array([0, 10, 500, 900])
    many = swirl.control(r["time"][ks], r["state"][ks])
    one = [swirl.control(r["time"][k], r["state"][k : k + 1])[0] for k in ks]
    assert list(many) == one
    assert r["reach_time"] is not None and r["summary"].startswith("reaches d < 0.5 m")


def test_evaluate_is_the_json_of_evaluate(repo, swirl, run_cli, tmp_path):
    """`auv_dgm.evaluate` is `auv-dgm evaluate --json`, number for number (both are the same
    serialisation of the same computation)."""
    states_csv = tmp_path / "s.csv"
    run_cli("sample-states", "--count", "12", "--seed", "3", "--out", str(states_csv))
    states = read_states(states_csv)
    np.testing.assert_allclose(auv_dgm.sample_states(12, seed=3), states, rtol=0, atol=1e-15)
    out = tmp_path / "e.json"
    run_cli(
        "evaluate",
        "--model", str(repo / SWIRL),
        "--initial-states", str(states_csv),
        "--json", str(out),
    )
    expected = json.loads(out.read_text())
    got = auv_dgm.evaluate(swirl, states)
    assert got == expected
    assert got["surrogate"]["J_baseline"] != got["surrogate"]["J_dgm"]


def test_optimal_is_the_json_of_optimal(repo, run_cli, tmp_path):
    """`auv_dgm.optimal` with a model's warm start is `auv-dgm optimal --model`."""
    states = auv_dgm.sample_states(2, seed=5)
    path = tmp_path / "s.csv"
    with open(path, "w") as f:
        f.write("x,y,vx,vy\n")
        for s in states:
            f.write(",".join(repr(float(v)) for v in s) + "\n")
    out = tmp_path / "o.json"
    run_cli(
        "optimal",
        "--disturbance", "constant",
        "--initial-states", str(path),
        "--model", str(repo / CONSTANT),
        "--json", str(out),
        "--quiet",
    )
    expected = json.loads(out.read_text())
    model = auv_dgm.load(repo / CONSTANT)
    got = auv_dgm.optimal(read_states(path), model=model)
    assert got == expected
    # Without a model: the paper's problem in the field named.
    cold = auv_dgm.optimal(states[:1], disturbance="constant")
    assert cold["surrogate"]["J_optimal"][0] > 0


def test_value_gradient_matches_finite_differences(swirl):
    """The exact gradient (input order t, x, y, vx, vy) against central differences of
    `Model.value` in f64; `value` is the value of `value_and_gradient`."""
    states = auv_dgm.sample_states(6, seed=9)
    t = np.linspace(0.0, 9.0, 6)
    v, g = swirl.value_and_gradient(t, states)
    assert v.shape == (6,) and g.shape == (6, 5) and v.dtype == np.float64
    np.testing.assert_array_equal(swirl.value(t, states), v)
    h = 1e-5
    for k in range(5):
        up, down = states.copy(), states.copy()
        tu, td = t.copy(), t.copy()
        if k == 0:
            tu += h
            td -= h
        else:
            up[:, k - 1] += h
            down[:, k - 1] -= h
        fd = (swirl.value(tu, up) - swirl.value(td, down)) / (2 * h)
        np.testing.assert_allclose(g[:, k], fd, rtol=1e-6, atol=1e-7)
    # The control is the gradient's velocity part: theta = atan2(-V_vy, -V_vx).
    np.testing.assert_allclose(
        swirl.control(t, states), np.arctan2(-g[:, 4], -g[:, 3]), rtol=0, atol=1e-15
    )


def test_layouts_and_dtypes_give_the_same_answers(swirl):
    """Fortran-ordered, strided, float32 and list inputs give the C-contiguous answer."""
    states = auv_dgm.sample_states(50, seed=1)
    ref = swirl.control(1.0, states)
    assert ref.shape == (50,) and ref.dtype == np.float64 and ref.flags.writeable
    np.testing.assert_array_equal(swirl.control(1.0, np.asfortranarray(states)), ref)
    wide = np.zeros((50, 8))
    wide[:, ::2] = states
    np.testing.assert_array_equal(swirl.control(1.0, wide[:, ::2]), ref)
    np.testing.assert_array_equal(swirl.control(1.0, states.tolist()), ref)
    f32 = states.astype(np.float32)
    np.testing.assert_array_equal(swirl.control(1.0, f32), swirl.control(1.0, f32.astype(np.float64)))
    assert swirl.control(0.0, np.zeros((0, 4))).shape == (0,)
    # The f32 lane engine: the same angles to f32 rounding.
    fast = swirl.control(1.0, states, fast=True)
    assert np.max(np.abs(np.angle(np.exp(1j * (fast - ref))))) < 1e-4
    with pytest.raises(ValueError, match="one time"):
        swirl.control(np.ones(50), states, fast=True)


def test_errors_are_python_exceptions_with_the_command_line_message(repo, swirl, run_cli, tmp_path):
    missing = tmp_path / "missing.safetensors"
    with pytest.raises(FileNotFoundError) as e:
        auv_dgm.load(missing)
    states_csv = tmp_path / "s.csv"
    run_cli("sample-states", "--count", "3", "--out", str(states_csv))
    p = run_cli(
        "evaluate", "--model", str(missing), "--initial-states", str(states_csv),
        "--json", str(tmp_path / "e.json"), check=False,
    )
    assert p.returncode == 1
    assert p.stderr.strip() == f"error: {e.value}"
    with pytest.raises(ValueError, match="not a readable safetensors file"):
        auv_dgm.load(repo / "README.md")
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        swirl.control(0.0, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="4 times for 5 states"):
        swirl.value(np.zeros(4), np.zeros((5, 4)))
    with pytest.raises(ValueError, match=r"states\[1, 2\] \(vx\)"):
        auv_dgm.evaluate(swirl, [[1.0, 1.0, 0.0, 0.0], [1.0, 1.0, np.inf, 0.0]])
    with pytest.raises(ValueError, match="four numbers"):
        swirl.rollout([1.0, 2.0])
    with pytest.raises(ValueError, match="expected one of swirl"):
        auv_dgm.load(repo / SWIRL, disturbance="tornado")
    with pytest.raises(ValueError, match="give a model"):
        auv_dgm.baseline_rollout([1.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="could not convert"):
        swirl.control(0.0, "not states")
    with pytest.raises((TypeError, ValueError)):
        swirl.control(0.0, np.zeros(4))
    # A field other than the model's: the command line's warning.
    with pytest.warns(UserWarning, match="was trained for"):
        auv_dgm.load(repo / SWIRL, disturbance="constant")


def test_the_bindings_refuse_what_the_command_line_refuses(repo, swirl, run_cli):
    # A state that is not a finite number: the command line's check, in its words.
    words = "`NaN` is not a finite number within ±1e8 (m, m/s)"
    for call in (swirl.control, swirl.value, swirl.value_and_gradient):
        with pytest.raises(ValueError) as e:
            call(0.0, [[np.nan, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]])
        assert "states[0, 0] (x)" in str(e.value) and words in str(e.value)
    p = run_cli("plan", "--model", str(repo / SWIRL), "--from", "nan,0,0,0", check=False)
    assert p.returncode == 1 and words in p.stderr, p.stderr
    # A time that is not finite, one for all states or one per state.
    for t in (np.inf, -np.inf, np.nan):
        with pytest.raises(ValueError, match="not a finite time"):
            swirl.control(t, [[1.0, 0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"t\[1\].*not a finite time"):
        swirl.value(np.array([0.0, np.inf]), np.zeros((2, 4)))
    # Numbers in messages in short form.
    with pytest.raises(ValueError) as e:
        swirl.rollout([1e300, 0.0, 0.0, 0.0])
    assert "`1e300`" in str(e.value) and "0000000000" not in str(e.value)


def test_obstacles_refuse_states_inside_them(repo, tmp_path):
    config = (repo / "missions" / "constant_obstacles.toml").read_text()
    model = auv_dgm.train(
        config + "\n[network]\nwidth = 6\nlayers = 1\n[sampling]\ninterior_points = 64\n"
        "terminal_points = 32\n",
        tmp_path / "run", steps=3, seed=1, progress=False,
    )
    assert len(model.protocol["obstacles"]) == 2
    with pytest.raises(ValueError, match="inside obstacle 0"):
        model.rollout([-3.0, -3.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"row 1 \(in obstacle 1\)|line 1 \(in obstacle 1\)"):
        auv_dgm.evaluate(model, [[5.0, 5.0, 0.0, 0.0], [2.6, 2.0, 0.0, 0.0]])
    states = auv_dgm.sample_states(20, seed=2, config=repo / "missions" / "constant_obstacles.toml")
    ev = auv_dgm.evaluate(model, states)
    assert set(ev["collisions"]) >= {"dgm", "baseline"}


TINY = {
    "network": {"width": 8, "layers": 2},
    "sampling": {"interior_points": 100, "terminal_points": 50},
    "training": {"checkpoint_every": 10},
}


def test_train_from_a_dict_a_string_and_a_file(tmp_path, repo):
    m = auv_dgm.train(TINY, tmp_path / "a", steps=20, seed=4, progress=False)
    assert m.problem["seed"] == 4 and m.problem["training"]["steps"] == 20
    assert m.problem["network"]["width"] == 8
    assert (tmp_path / "a" / "checkpoint.safetensors").is_file()
    text = "[network]\nwidth = 8\nlayers = 2\n[sampling]\ninterior_points = 100\nterminal_points = 50\n"
    s = auv_dgm.train(text, tmp_path / "b", steps=20, seed=4, progress=False)
    f = tmp_path / "tiny.toml"
    f.write_text(text)
    p = auv_dgm.train(str(f), tmp_path / "c", steps=20, seed=4, progress=False)
    states = auv_dgm.sample_states(5, seed=0)
    # The same configuration and seed: the same network, whichever way it was given.
    np.testing.assert_array_equal(m.value(0.0, states), s.value(0.0, states))
    np.testing.assert_array_equal(m.value(0.0, states), p.value(0.0, states))
    with pytest.raises(ValueError, match="already holds a run"):
        auv_dgm.train(TINY, tmp_path / "a", steps=20, progress=False)
    with pytest.raises(ValueError, match="unknown field `widht`"):
        auv_dgm.train({"network": {"widht": 3}}, tmp_path / "d", steps=2, progress=False)
    with pytest.raises(ValueError, match="<config string>"):
        auv_dgm.train("[network]\nwidth = -1\n", tmp_path / "e", steps=2, progress=False)
    with pytest.raises(FileNotFoundError):
        auv_dgm.train(tmp_path / "nothing.toml", tmp_path / "f", steps=2, progress=False)
    with pytest.raises(ValueError, match="None"):
        auv_dgm.train({"seed": None}, tmp_path / "g", steps=2, progress=False)


def test_ctrl_c_stops_training_with_a_checkpoint_that_resumes(tmp_path):
    out = tmp_path / "long"
    stop = threading.Event()

    def interrupter():
        # Ctrl-C after 2 s, repeated each second until the call returns (one interrupt that
        # arrives between two polls of the signal flag must not leave the run going).
        stop.wait(2.0)
        while not stop.is_set():
            _thread.interrupt_main()
            stop.wait(1.0)

    t0 = time.monotonic()
    worker = threading.Thread(target=interrupter, daemon=True)
    worker.start()
    with pytest.raises(KeyboardInterrupt) as e:
        auv_dgm.train(TINY, out, steps=10_000_000, seed=2, progress=False)
    stop.set()
    worker.join()
    assert time.monotonic() - t0 < 60
    message = str(e.value)
    assert "--resume" in message, message
    done = int(re.search(r"after step (\d+)", message).group(1))
    assert done > 0
    m = auv_dgm.resume(out, steps=done + 5, progress=False)
    assert m.problem["training"]["steps"] == done + 5


def test_long_calls_release_the_gil(swirl):
    """Python code runs while batches of controls are computed on another thread: the main
    thread's loop never waits as long as the worker's call (about a second), as it would if
    the call held the GIL."""
    states = auv_dgm.sample_states(10_000, seed=1)
    seconds = []
    worker = threading.Thread(
        target=lambda: seconds.extend(swirl._time_control(0.0, states, repeats=60))
    )
    stamps = [time.perf_counter()]
    worker.start()
    while worker.is_alive():
        stamps.append(time.perf_counter())
    worker.join()
    call = sum(seconds)
    gap = max(np.diff(stamps))
    assert call > 0.2, call
    assert gap < call / 3, (gap, call)


def test_a_gridded_model_from_python(repo, tmp_path, run_cli):
    """A mission in the NorKyst forecast: ring states in the water as `sample-states
    --distance` draws them, a model whose forecast moved, loaded with `current_file`."""
    import shutil

    forecast = tmp_path / "forecast.nc"
    shutil.copy(repo / "data" / "norkyst800_subset_16Nov2015.nc", forecast)
    mission = (repo / "missions" / "norkyst.toml").read_text().replace(
        "../data/norkyst800_subset_16Nov2015.nc", "forecast.nc"
    ).replace("[sampling]\n", "[sampling]\ninterior_points = 64\nterminal_points = 32\n")
    config = tmp_path / "mission.toml"
    config.write_text(mission + "[network]\nwidth = 6\nlayers = 1\n")
    states = auv_dgm.sample_states(5, seed=7, config=config, distance=(15000.0, 35000.0))
    out = tmp_path / "s.csv"
    run_cli("sample-states", "--config", str(config), "--distance", "15000,35000", "--count", "5",
            "--seed", "7", "--out", str(out))
    np.testing.assert_allclose(states, read_states(out), rtol=1e-15, atol=1e-9)
    model = auv_dgm.train(str(config), tmp_path / "run", steps=2, progress=False)
    assert model.protocol["obstacles"][-1]["kind"] == "land"
    # A dynamic vehicle in a forecast: the tracking law by the forecast rule, so the value is
    # the kinematic vehicle's (no velocity in its gradient) and the time-to-go output.
    assert model.problem["controller"]["law"] == "tracking"
    assert model.problem["network"]["output"]["kind"] == "time_to_go"
    _, g = model.value_and_gradient(100.0, states)
    assert not g[:, 3:].any()
    moved = tmp_path / "moved.nc"
    forecast.rename(moved)
    with pytest.raises(ValueError, match="--current-file"):
        auv_dgm.load(tmp_path / "run" / "model.safetensors")
    m = auv_dgm.load(tmp_path / "run" / "model.safetensors", current_file=moved)
    r = m.rollout(states[0])
    assert r["state"].shape == (2881, 4)


def test_a_kinematic_model_from_python(repo, tmp_path):
    """A kinematic vehicle's model: its problem names the vehicle, states may be given as
    positions (N, 2), and the control is the heading against the value's position gradient,
    theta = atan2(-V_y, -V_x)."""
    mission = (repo / "missions" / "norkyst_kinematic.toml").read_text().replace(
        "../data/norkyst800_subset_16Nov2015.nc",
        str(repo / "data" / "norkyst800_subset_16Nov2015.nc"),
    ).replace("[sampling]\n", "[sampling]\ninterior_points = 64\nterminal_points = 32\n")
    config = tmp_path / "mission.toml"
    config.write_text(mission + "[network]\nwidth = 6\nlayers = 1\n")
    states = auv_dgm.sample_states(4, seed=7, config=config, distance=(15000.0, 35000.0))
    assert states.shape == (4, 4) and not states[:, 2:].any()
    model = auv_dgm.train(str(config), tmp_path / "run", steps=2, progress=False)
    assert model.protocol["vehicle"] == {"kinematic": {"speed": 2.0}}
    assert model.problem["vehicle"]["kind"] == "kinematic"
    positions = np.ascontiguousarray(states[:, :2])
    u2 = model.control(100.0, positions)
    np.testing.assert_array_equal(u2, model.control(100.0, states))
    _, g = model.value_and_gradient(100.0, positions)
    assert not g[:, 3:].any()  # no velocity in a kinematic vehicle's state
    # The heading against the value's gradient, or (the obstacle guard, a forecast mission's
    # default: 300 s of look-ahead) one of the guard's 72 headings where that one's path
    # would run aground.
    assert model.problem["controller"]["guard_lookahead"] == 300.0
    # (numpy's arctan2 and Rust's atan2 may differ in the last bit: 1e-12, not equality.)
    raw = np.arctan2(-g[:, 2], -g[:, 1])
    fan = np.isclose(np.mod(u2 * 72 / (2 * np.pi) + 0.5, 1.0), 0.5, atol=1e-9)
    assert np.all(np.isclose(u2, raw, rtol=0, atol=1e-12) | fan), (u2 - raw, fan)
    # Terminal guidance (a forecast mission's default, 3 target radii): 1 km east of the
    # target every path heads due west, at one time, per-state times and on the fast path.
    assert model.problem["controller"]["capture_radius"] == 1500.0
    near = np.array([[-2824000.0 + 1000.0, -1298000.0]])
    for u in (model.control(100.0, near), model.control(np.array([100.0]), near),
              model.control(100.0, near, fast=True)):
        np.testing.assert_allclose(u, [np.pi], atol=1e-12)
    r = model.rollout(states[0])
    assert not r["state"][:, 2:].any()
    # A network trained for two steps, kept off the land by the guard.
    assert r["collision_time"] is None
    # The rollout's controls, step by step, carrying the guard's memory, from a start in an
    # inlet 800 m wide (where the guard turns most headings).
    r = model.rollout([-2830745.0, -1321909.0, 0.0, 0.0])
    deflected, turned = None, 0
    for k in range(len(r["time"]) - 1):
        u, deflected = model.control_remembering(r["time"][k], r["state"][k : k + 1], deflected)
        assert u[0] == r["control"][k], k
        turned += int(not np.isnan(deflected[0]))
    assert turned > 0
    with pytest.raises(ValueError, match="deflected: 2 headings for 1 states"):
        model.control_remembering(100.0, positions[:1], np.zeros(2))
