"""The bindings against the command line on fresh states of one seed.

    python python/examples/compare_with_cli.py [--seed 7] [--count 200] [--model models/best_swirl.safetensors]

Draws the states with `auv-dgm sample-states --seed S`, runs `auv-dgm evaluate --json` on them
and `auv-dgm plan` from the first three, and prints whether `auv_dgm.evaluate` and
`Model.rollout` give the same numbers (the JSON equal as data; every printed field of the plan
equal as text). Needs the release binary (`cargo build --release`) or $AUV_DGM_BIN.
"""

import argparse
import csv
import json
import os
import pathlib
import subprocess
import tempfile

import numpy as np

import auv_dgm

REPO = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--model", default=str(REPO / "models" / "best_swirl.safetensors"))
    args = ap.parse_args()
    cli = os.environ.get("AUV_DGM_BIN", str(REPO / "target" / "release" / "auv-dgm"))
    run = lambda *a: subprocess.run([cli, *a], capture_output=True, text=True, check=True).stdout
    with tempfile.TemporaryDirectory() as d:
        states_csv, out = pathlib.Path(d) / "s.csv", pathlib.Path(d) / "e.json"
        run("sample-states", "--count", str(args.count), "--seed", str(args.seed), "--out", str(states_csv))
        run("evaluate", "--model", args.model, "--initial-states", str(states_csv), "--json", str(out))
        with open(states_csv) as f:
            states = np.array([[float(r[k]) for k in ("x", "y", "vx", "vy")] for r in csv.DictReader(f)])
        model = auv_dgm.load(args.model)
        same_eval = auv_dgm.evaluate(model, states) == json.loads(out.read_text())
    same_plan = True
    for s in states[:3]:
        lines = run("plan", "--model", args.model, "--from", ",".join(repr(float(v)) for v in s)).splitlines()[1:]
        r = model.rollout(s)
        for k, line in enumerate(lines):
            theta = f"{r['control'][k]:.6f}" if k + 1 < len(lines) else ""
            mine = [f"{r['time'][k]:.10f}"] + [f"{r['state'][k, j]:.6f}" for j in range(4)]
            mine += [theta, f"{r['distance'][k]:.6f}", f"{r['cost_so_far'][k]:.6f}"]
            same_plan &= line.split(",") == mine
    print(f"seed {args.seed}, {len(states)} states: evaluate identical: {same_eval}; plan identical on 3 states: {same_plan}")


if __name__ == "__main__":
    main()
