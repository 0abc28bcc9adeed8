"""Many missions at once: a sweep of one base mission over lists of values, each point a Ray
task that trains (or warm-starts, or loads a model) and evaluates on the sweep's states.

    python -m auv_dgm.sweep SPEC.toml --out DIR [--address ADDR] [--serial]

or ``auv_dgm.sweep.run(spec, out)``. The spec (TOML; paths relative to it)::

    mission = "mission.toml"        # the base mission
    initial_states = "states.csv"   # evaluated at every point (x,y[,vx,vy] or lon,lat)
    mode = "cross"                  # every combination of the lists, or "zip": side by side
    num_cpus = 1                    # per task (the engine's threads match)
    max_retries = 3                 # a task whose worker dies is run again, up to this often
    preset = "quick"                # the recipe (a value "preset" sweeps it)
    optimal = false                 # the optimum at every point (gap to it in the summary)
    truths = []                     # an ensemble: every controller also sailed in each field
    [values]                        # dotted keys of the mission, or seed/preset/init/model/truth
    seed = [0, 1]
    "training.steps" = [2000, 4000]

Each point writes ``DIR/points/NAME/`` (NAME from its values and a hash of them, the same on
every run): ``run/`` (the training run), ``started.json`` (process and node of each attempt),
and last, by an atomic rename, ``result.json``: a point with it is done and a rerun skips it.
A point that fails for its own reason (a bad value) writes ``error.json`` instead, is listed
with its error, and is tried again by the next run. The sweep writes ``DIR/summary.csv``,
``DIR/summary.json`` and ``DIR/report.md`` (with figures when matplotlib is installed).

Ray is optional (``pip install "./python[ray]"``): ``--address`` or ``RAY_ADDRESS`` joins a
cluster, otherwise a local Ray starts here; without Ray the points run one after another.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import os
import re
import socket
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

#: Value keys that are not keys of the mission.
SPECIAL_KEYS = ("seed", "preset", "init", "model", "truth")
#: Value keys whose values are files, relative to the spec.
PATH_KEYS = ("init", "model", "truth", "disturbance.file")
SPEC_KEYS = {
    "mission",
    "initial_states",
    "mode",
    "num_cpus",
    "max_retries",
    "preset",
    "optimal",
    "truths",
    "values",
}


class SpecError(ValueError):
    """A sweep spec that cannot be run: the message names the file and the key."""


def _fail(path: Path, key: str, why: str) -> SpecError:
    return SpecError(f"{path}: `{key}` {why}")


def load_spec(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads and checks a sweep spec; paths in it become absolute (relative to the spec)."""
    path = Path(path).resolve()
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SpecError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not TOML: {e}") from None
    for k in raw:
        if k not in SPEC_KEYS:
            raise _fail(path, k, f"is not a spec key (known: {', '.join(sorted(SPEC_KEYS))})")
    here = path.parent

    def file(key: str, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise _fail(path, key, f"must be a file name, got {value!r}")
        p = (here / value).resolve()
        if not p.is_file():
            raise _fail(path, key, f"names {p}, which is not a file")
        return str(p)

    for k in ("mission", "initial_states"):
        if k not in raw:
            raise _fail(path, k, "is required")
    spec: dict[str, Any] = {
        "spec": str(path),
        "mission": file("mission", raw["mission"]),
        "initial_states": file("initial_states", raw["initial_states"]),
        "mode": raw.get("mode", "cross"),
        "num_cpus": raw.get("num_cpus", 1),
        "max_retries": raw.get("max_retries", 3),
        "preset": raw.get("preset", "quick"),
        "optimal": raw.get("optimal", False),
        "truths": [file(f"truths[{i}]", t) for i, t in enumerate(raw.get("truths", []))],
    }
    if spec["mode"] not in ("cross", "zip"):
        raise _fail(path, "mode", f'must be "cross" or "zip", got {spec["mode"]!r}')
    for k, lo in (("num_cpus", 1), ("max_retries", 0)):
        v = spec[k]
        if not isinstance(v, int) or isinstance(v, bool) or v < lo:
            raise _fail(path, k, f"must be a whole number >= {lo}, got {v!r}")
    if not isinstance(spec["optimal"], bool):
        raise _fail(path, "optimal", f"must be true or false, got {spec['optimal']!r}")
    values = raw.get("values", {})
    if not isinstance(values, dict):
        raise _fail(path, "values", "must be a table of lists")
    swept: dict[str, list[Any]] = {}
    for k, v in values.items():
        if not isinstance(v, list) or not v:
            raise _fail(path, f"values.{k}", f"must be a non-empty list, got {v!r}")
        if k not in SPECIAL_KEYS and "." not in k:
            raise _fail(
                path,
                f"values.{k}",
                "must be a dotted key of the mission (such as training.steps) or one of "
                + ", ".join(SPECIAL_KEYS),
            )
        if k in PATH_KEYS:
            v = [file(f"values.{k}[{i}]", x) for i, x in enumerate(v)]
        swept[k] = v
    if "init" in swept and "model" in swept:
        raise _fail(path, "values.model", "and values.init exclude each other")
    if spec["mode"] == "zip" and len({len(v) for v in swept.values()}) > 1:
        lengths = ", ".join(f"{k}: {len(v)}" for k, v in swept.items())
        raise _fail(path, "mode", f'"zip" needs lists of one length ({lengths})')
    spec["values"] = swept
    return spec


def _mission(path: str) -> dict[str, Any]:
    """The base mission as a dict, its forecast file made absolute (it is relative to the
    mission file, which the points do not share a folder with)."""
    mission = tomllib.loads(Path(path).read_text())
    dist = mission.get("disturbance", {})
    if isinstance(dist.get("file"), str) and not os.path.isabs(dist["file"]):
        dist["file"] = str((Path(path).parent / dist["file"]).resolve())
    return mission


def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _toml_value(v: Any) -> str:
    """`v` as a TOML value on one line (tables inline, as a mission's lon/lat target must be)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise SpecError(f"a mission value of type {type(v).__name__} cannot be written as TOML: {v!r}")


def to_toml(mission: dict[str, Any]) -> str:
    """A mission dict as TOML text: its sections as tables, everything in them on one line."""
    top = [f"{_key(k)} = {_toml_value(v)}" for k, v in mission.items() if not isinstance(v, dict)]
    parts = ["\n".join(top)] if top else []
    for k, v in mission.items():
        if isinstance(v, dict):
            body = "\n".join(f"{_key(a)} = {_toml_value(b)}" for a, b in v.items())
            parts.append(f"[{_key(k)}]\n{body}")
    return "\n\n".join(parts) + "\n"


def _set(table: dict[str, Any], dotted: str, value: Any) -> None:
    *parents, last = dotted.split(".")
    for p in parents:
        table = table.setdefault(p, {})
        if not isinstance(table, dict):
            raise SpecError(f"`{dotted}`: `{p}` is a value of the mission, not a table")
    table[last] = value


def _label(value: Any) -> str:
    if isinstance(value, str) and os.sep in value:
        value = Path(value).stem
    if isinstance(value, (list, tuple)):
        return "x".join(_label(v) for v in value)
    if isinstance(value, dict):
        return "x".join(f"{k}{_label(v)}" for k, v in value.items())
    return re.sub(r"[^A-Za-z0-9.+-]", "", str(value))


def point_name(values: dict[str, Any]) -> str:
    """A point's folder name: its values, short, then 8 hex digits of their hash (stable
    across runs and machines)."""
    text = "_".join(f"{k.split('.')[-1]}={_label(v)}" for k, v in values.items()) or "base"
    digest = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:8]
    return f"{text[:60]}-{digest}"


def expand(spec: dict[str, Any]) -> list[dict[str, Any]]:
    """The sweep's points, in order: each its values, name and the task that runs it."""
    keys = list(spec["values"])
    lists = [spec["values"][k] for k in keys]
    combos = zip(*lists) if spec["mode"] == "zip" else itertools.product(*lists)
    base = _mission(spec["mission"])
    points = []
    for combo in combos:
        values = dict(zip(keys, combo))
        mission = json.loads(json.dumps(base))
        for k, v in values.items():
            if k not in SPECIAL_KEYS:
                _set(mission, k, v)
        points.append(
            {
                "name": point_name(values),
                "values": values,
                "mission": mission,
                "seed": values.get("seed"),
                "preset": values.get("preset", spec["preset"]),
                "init": values.get("init"),
                "model": values.get("model"),
                "truth": values.get("truth"),
                "truths": spec["truths"],
                "initial_states": spec["initial_states"],
                "optimal": spec["optimal"],
                "num_cpus": spec["num_cpus"],
            }
        )
    return points


def _write_json(path: Path, value: Any) -> None:
    """Writes `value` as JSON through a temporary file and a rename (never half a file)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(value, indent=1, sort_keys=True))
    os.replace(tmp, path)


_THREADS: int | None = None


def _use_threads(n: int) -> None:
    """The engine's threads, once per process (a Ray worker runs many tasks)."""
    global _THREADS
    if _THREADS is None:
        import auv_dgm

        try:
            auv_dgm.set_threads(n)
        except ValueError:
            pass  # this process's engine already runs; it keeps its threads
        _THREADS = n


def _scores(ev: dict[str, Any]) -> dict[str, Any]:
    """What the summary keeps of an evaluation."""
    o, c = ev["original"], ev["collisions"]
    return {
        "mean_arrival": o["mean_J_dgm"],
        "baseline_mean_arrival": o["mean_J_baseline"],
        "mean_surrogate_cost": ev["surrogate"]["mean_J_dgm"],
        "collisions": c["dgm"],
        "baseline_collisions": c["baseline"],
        "gap_optimal": o.get("relative_gap_dgm"),
        "arrival": o["J_dgm"],
        "baseline_arrival": o["J_baseline"],
        "aground": c.get("dgm_states", []),
        "baseline_aground": c.get("baseline_states", []),
    }


MAP_NODES = 300
"""The most nodes kept of each trajectory for the ensemble's map."""


def trajectories(model: Any, states: Any, truths: list[str]) -> dict[str, Any]:
    """The controller's closed-loop paths from every start, planned in its forecast and sailed
    in each of `truths` (positions in metres, at most `MAP_NODES` nodes each, the last kept):
    the ensemble's map."""
    runs = []
    for field in [None, *truths]:
        for i, s in enumerate(states):
            r = model.rollout(s, truth=field)
            xy = r["state"][:, :2]
            keep = list(range(0, len(xy), max(1, -(-len(xy) // MAP_NODES))))
            if keep[-1] != len(xy) - 1:
                keep.append(len(xy) - 1)
            runs.append(
                {
                    "field": field or "forecast",
                    "start": i,
                    "x": [float(xy[k, 0]) for k in keep],
                    "y": [float(xy[k, 1]) for k in keep],
                    "reach_time": r["reach_time"],
                    "collision_time": r["collision_time"],
                }
            )
    return {"target": [float(v) for v in r["target"]], "radius": float(r["radius"]), "runs": runs}


def run_point(task: dict[str, Any], out: str) -> dict[str, Any]:
    """Runs one point into ``out/points/NAME`` (or returns its result if done): the Ray
    task, and the serial path's step."""
    import auv_dgm

    folder = Path(out) / "points" / task["name"]
    done = folder / "result.json"
    if done.is_file():
        result = json.loads(done.read_text())
        result["ran"] = False
        return result
    folder.mkdir(parents=True, exist_ok=True)
    started = folder / "started.json"
    attempts = json.loads(started.read_text()) if started.is_file() else []
    attempts.append({"pid": os.getpid(), "node": socket.gethostname(), "time": time.time()})
    _write_json(started, attempts)
    (folder / "error.json").unlink(missing_ok=True)
    _use_threads(task["num_cpus"])
    result: dict[str, Any] = {
        "name": task["name"],
        "values": task["values"],
        "node": socket.gethostname(),
        "attempts": len(attempts),
    }
    try:
        t0 = time.perf_counter()
        if task["model"]:
            model = auv_dgm.load(task["model"])
        else:
            mission = folder / "mission.toml"
            tmp = folder / ".mission.toml.tmp"
            tmp.write_text(to_toml(task["mission"]))
            os.replace(tmp, mission)
            model = auv_dgm.train(
                mission,
                folder / "run",
                seed=task["seed"],
                progress=False,
                preset=task["preset"],
                force=True,
                init=task["init"],
            )
        result["train_seconds"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        states = auv_dgm.read_states(task["initial_states"], model)
        ev = auv_dgm.evaluate(model, states, optimal=task["optimal"], truth=task["truth"])
        result.update(_scores(ev))
        result["scored_in"] = task["truth"] or "forecast"
        result["members"] = [
            {"truth": t, **_scores(auv_dgm.evaluate(model, states, truth=t))}
            for t in task["truths"]
        ]
        if task["truths"]:
            _write_json(folder / "trajectories.json", trajectories(model, states, task["truths"]))
        result["eval_seconds"] = time.perf_counter() - t1
    except Exception as e:  # the point's own failure: recorded, the sweep goes on
        result.update(status="failed", error=f"{type(e).__name__}: {e}")
        _write_json(folder / "error.json", result)
        result["ran"] = True
        return result
    result["status"] = "ok"
    _write_json(done, result)
    result["ran"] = True
    return result


def _execute(
    points: list[dict[str, Any]],
    out: Path,
    spec: dict[str, Any],
    address: str | None,
    serial: bool,
    local_cpus: int | None,
) -> tuple[list[dict[str, Any]], str]:
    """Runs the points on Ray (or one after another); returns the results and how they ran."""
    try:
        import ray
    except ImportError:
        ray = None
    if serial or ray is None:
        how = "serially" if serial else "serially (Ray is not installed: pip install './python[ray]')"
        print(f"sweep: {len(points)} points, {how}", file=sys.stderr)
        return [_report(i, len(points), run_point(p, str(out))) for i, p in enumerate(points)], how
    address = address or os.environ.get("RAY_ADDRESS")
    if not ray.is_initialized():
        if address:
            ray.init(address=address, logging_level="warning")
        else:
            ray.init(num_cpus=local_cpus, include_dashboard=False, logging_level="warning")
    how = f"on Ray ({'cluster ' + address if address else 'local'}, {ray.cluster_resources().get('CPU', 0):g} CPUs)"
    print(f"sweep: {len(points)} points {how}", file=sys.stderr)
    task = ray.remote(num_cpus=spec["num_cpus"], max_retries=spec["max_retries"])(run_point)
    refs = {task.remote(p, str(out)): i for i, p in enumerate(points)}
    results: list[dict[str, Any] | None] = [None] * len(points)
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        i = refs[ready[0]]
        try:
            r = ray.get(ready[0])
        except ray.exceptions.RayError as e:
            r = {
                "name": points[i]["name"],
                "values": points[i]["values"],
                "status": "failed",
                "error": f"lost after {spec['max_retries']} retries: {type(e).__name__}",
                "ran": True,
            }
        results[i] = _report(sum(x is not None for x in results), len(points), r)
    return [r for r in results if r is not None], how


def _report(k: int, n: int, r: dict[str, Any]) -> dict[str, Any]:
    if r.get("status") == "ok":
        what = (
            f"arrival {r['mean_arrival']:.1f} s, {r['collisions']} aground"
            + ("" if r["ran"] else " (done before)")
        )
    else:
        what = f"FAILED: {r.get('error')}"
    print(f"[{k + 1}/{n}] {r['name']}: {what}", file=sys.stderr)
    return r


def run(
    spec: str | os.PathLike[str] | dict[str, Any],
    out: str | os.PathLike[str],
    address: str | None = None,
    serial: bool = False,
    local_cpus: int | None = None,
) -> list[dict[str, Any]]:
    """Runs the sweep `spec` (a spec file, or the dict of :func:`load_spec`) into `out`;
    returns one result per point, in the spec's order (as ``summary.json``)."""
    from . import sweep_report

    if not isinstance(spec, dict):
        spec = load_spec(spec)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    points = expand(spec)
    t0 = time.perf_counter()
    results, how = _execute(points, out, spec, address, serial, local_cpus)
    wall = time.perf_counter() - t0
    sweep_report.write(results, spec, out, how, wall)
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m auv_dgm.sweep", description=__doc__.split("\n")[0])
    ap.add_argument("spec", help="the sweep spec (TOML)")
    ap.add_argument("--out", required=True, help="the sweep's folder")
    ap.add_argument("--address", help="a Ray cluster to join (default: $RAY_ADDRESS, else a local Ray)")
    ap.add_argument("--serial", action="store_true", help="run the points one after another, without Ray")
    ap.add_argument("--local-cpus", type=int, help="CPUs of the local Ray (default: all)")
    a = ap.parse_args(argv)
    try:
        results = run(a.spec, a.out, a.address, a.serial, a.local_cpus)
    except SpecError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    failed = [r for r in results if r.get("status") != "ok"]
    print(
        f"{len(results) - len(failed)} of {len(results)} points done -> {Path(a.out) / 'summary.csv'}",
        file=sys.stderr,
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
