"""Sweeps: Ray and serial give the same summary, a killed worker's task is retried, a rerun
does no work, a failing point is reported and the others go on, ensembles across truths."""

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import auv_dgm
from auv_dgm import sweep

ray = pytest.importorskip("ray", reason="the sweep's Ray tests need pip install './python[ray]'")

TINY = """[network]
width = 6
layers = 1
[sampling]
interior_points = 128
terminal_points = 64
"""


def write_spec(tmp_path, values: str, mission: str = TINY, extra: str = "", states: int = 4):
    (tmp_path / "mission.toml").write_text(mission)
    s = auv_dgm.sample_states(states, seed=3)
    np.savetxt(tmp_path / "states.csv", s, delimiter=",", header="x,y,vx,vy", comments="")
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'mission = "mission.toml"\ninitial_states = "states.csv"\n' + extra + "[values]\n" + values
    )
    return spec


def numbers(results):
    return {
        r["name"]: (r["status"], r["mean_surrogate_cost"], r["mean_arrival"], r["collisions"],
                    r["arrival"], r["baseline_arrival"])
        for r in results
    }


def test_ray_and_serial_agree_and_a_rerun_does_no_work(tmp_path):
    spec = write_spec(tmp_path, 'seed = [0, 1]\n"training.steps" = [20, 40]\n', extra="num_cpus = 1\n")
    serial = sweep.run(spec, tmp_path / "serial", serial=True)
    try:
        on_ray = sweep.run(spec, tmp_path / "ray", local_cpus=2)
        assert len(on_ray) == 4 and all(r["status"] == "ok" and r["ran"] for r in on_ray)
        assert numbers(on_ray) == numbers(serial)
        # The networks differ from point to point: the equality is of four trainings.
        assert len({r["mean_surrogate_cost"] for r in on_ray}) == 4
        # Names are the values' and the same on every run; one folder per point.
        assert [r["name"] for r in on_ray] == [p["name"] for p in sweep.expand(sweep.load_spec(spec))]
        assert sorted(os.listdir(tmp_path / "ray" / "points")) == sorted(r["name"] for r in on_ray)
        done = tmp_path / "ray" / "points" / on_ray[0]["name"] / "result.json"
        stamp = done.stat().st_mtime_ns
        again = sweep.run(spec, tmp_path / "ray", local_cpus=2)
        assert not any(r["ran"] for r in again)
        assert numbers(again) == numbers(on_ray)
        assert done.stat().st_mtime_ns == stamp
    finally:
        ray.shutdown()
    rows = (tmp_path / "ray" / "summary.csv").read_text().splitlines()
    assert rows[0].startswith("name,seed,training.steps,status,collisions") and len(rows) == 5
    summary = json.loads((tmp_path / "ray" / "summary.json").read_text())
    assert [p["name"] for p in summary["points"]] == [r["name"] for r in again]
    report = (tmp_path / "ray" / "report.md").read_text()
    assert "4 done" in report and "figures/by_seed.png" in report
    assert (tmp_path / "ray" / "figures" / "by_training_steps.svg").is_file()


def test_a_killed_worker_is_retried_and_the_summary_is_complete(tmp_path):
    spec = write_spec(
        tmp_path, 'seed = [0, 1]\n"training.steps" = [3000]\n', extra="num_cpus = 1\nmax_retries = 2\n"
    )
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "auv_dgm.sweep", str(spec), "--out", str(out), "--local-cpus", "2"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.time() + 120
        started = None
        while time.time() < deadline and started is None:
            found = sorted((out / "points").glob("*/started.json")) if (out / "points").is_dir() else []
            if found:
                started = found[0]
            time.sleep(0.05)
        assert started is not None, "no task started"
        victim = json.loads(started.read_text())[0]["pid"]
        os.kill(victim, signal.SIGKILL)
        log, _ = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, log
    points = json.loads((out / "summary.json").read_text())["points"]
    assert len(points) == 2 and all(p["status"] == "ok" for p in points), log
    killed = next(p for p in points if p["name"] == started.parent.name)
    assert killed["attempts"] == 2
    attempts = json.loads(started.read_text())
    assert attempts[0]["pid"] == victim and attempts[1]["pid"] != victim


def test_a_failing_point_is_reported_and_the_others_go_on(tmp_path, capsys):
    spec = write_spec(tmp_path, '"network.width" = [6, 4096]\n"training.steps" = [20]\n')
    code = sweep.main([str(spec), "--out", str(tmp_path / "out"), "--serial"])
    assert code == 1
    points = json.loads((tmp_path / "out" / "summary.json").read_text())["points"]
    ok, bad = points
    assert ok["status"] == "ok" and bad["status"] == "failed"
    assert "network.width" in bad["error"] and "1024" in bad["error"], bad["error"]
    folder = tmp_path / "out" / "points" / bad["name"]
    assert (folder / "error.json").is_file() and not (folder / "result.json").exists()
    assert "failed:" in (tmp_path / "out" / "report.md").read_text()


@pytest.mark.parametrize(
    "text, says",
    [
        ('mision = "m.toml"\n', "`mision` is not a spec key"),
        ('mission = "mission.toml"\ninitial_states = "states.csv"\nmode = "zip"\n[values]\nseed = [0, 1]\n"training.steps" = [1]\n', "one length"),
        ('mission = "mission.toml"\ninitial_states = "nowhere.csv"\n', "`initial_states` names"),
        ('mission = "mission.toml"\ninitial_states = "states.csv"\n[values]\nsteps = [1]\n', "`values.steps` must be a dotted key"),
        ('mission = "mission.toml"\ninitial_states = "states.csv"\nnum_cpus = 0\n', "`num_cpus` must be a whole number >= 1"),
    ],
)
def test_bad_specs_are_refused_by_file_and_key(tmp_path, text, says):
    write_spec(tmp_path, "")
    spec = tmp_path / "bad.toml"
    spec.write_text(text)
    with pytest.raises(sweep.SpecError) as e:
        sweep.load_spec(spec)
    assert str(spec) in str(e.value) and says in str(e.value)


def test_an_ensemble_across_truths(repo, tmp_path, run_cli):
    """A NorKyst controller sailed in the forecast itself and in a perturbed truth: the member
    that is the forecast scores as the forecast does; the spread and groundings per start."""
    forecast = repo / "data" / "norkyst800_subset_16Nov2015.nc"
    truth = tmp_path / "truth.nc"
    run_cli("perturb", "--forecast", str(forecast), "--out", str(truth), "--time-shift", "1",
            "--rms", "0.2", "--length", "20000", "--period", "43200", "--seed", "5")
    mission = (repo / "missions" / "norkyst_kinematic.toml").read_text().replace(
        "../data/norkyst800_subset_16Nov2015.nc", str(forecast)
    ).replace("[sampling]\n", "[sampling]\ninterior_points = 64\nterminal_points = 32\n")
    mission += "[network]\nwidth = 6\nlayers = 1\n"
    (tmp_path / "mission.toml").write_text(mission)
    s = auv_dgm.sample_states(3, seed=7, config=tmp_path / "mission.toml", distance=(15000.0, 25000.0))
    np.savetxt(tmp_path / "states.csv", s[:, :2], delimiter=",", header="x,y", comments="")
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'mission = "mission.toml"\ninitial_states = "states.csv"\n'
        f'truths = ["{forecast}", "truth.nc"]\n[values]\n"training.steps" = [2]\n'
    )
    (r,) = sweep.run(spec, tmp_path / "out", serial=True)
    assert r["status"] == "ok", r.get("error")
    same, other = r["members"]
    assert same["arrival"] == r["arrival"] and same["collisions"] == r["collisions"]
    e = json.loads((tmp_path / "out" / "summary.json").read_text())["points"][0]["ensemble"]
    assert e["members"] == 2 and len(e["dgm"]["per_start"]) == 3
    for q in e["dgm"]["per_start"]:
        assert q["least"] <= q["median"] <= q["largest"] and 0 <= q["aground_share"] <= 1
    spread = np.mean([abs(a - b) for a, b in zip(same["arrival"], other["arrival"])])
    assert e["dgm"]["spread"] == pytest.approx(spread)
    assert "Ensemble of" in (tmp_path / "out" / "report.md").read_text()
    paths = json.loads((tmp_path / "out" / "points" / r["name"] / "trajectories.json").read_text())
    runs = {(p["field"], p["start"]): p for p in paths["runs"]}
    fields = list(dict.fromkeys(p["field"] for p in paths["runs"]))
    assert len(runs) == 9 and fields[0] == "forecast" and fields[2].endswith("truth.nc")
    for i in range(3):
        planned, sailed = runs[("forecast", i)], runs[(fields[1], i)]
        assert planned["x"] == sailed["x"] and planned["y"] == sailed["y"]
        assert planned["x"][0] == pytest.approx(s[i, 0]) and len(planned["x"]) <= sweep.MAP_NODES + 1
        assert runs[(fields[2], i)]["x"] != planned["x"]
    if importlib.util.find_spec("matplotlib"):
        assert (tmp_path / "out" / "figures" / f"ensemble_map_{r['name']}.svg").is_file()
