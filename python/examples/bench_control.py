"""Speed of the bindings: a batch of 10^4 control queries from Python against the same batch
inside Rust, alternating the two in one process.

    python python/examples/bench_control.py [--model models/best_swirl.safetensors] [--rounds 21] [--seed 1]

Prints the median (and minimum) seconds of each and their ratio. The Rust figure is
`Model._time_control`: the same `DgmPolicy` batch call timed inside Rust, with no Python in
the loop; the Python figure is `Model.control` timed with `time.perf_counter` around the call
(argument conversion, the GIL released and taken back, the result array).
"""

import argparse
import pathlib
import statistics
import time

import auv_dgm

REPO = pathlib.Path(__file__).resolve().parents[2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default=str(REPO / "models" / "best_swirl.safetensors"))
    ap.add_argument("--count", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=21)
    ap.add_argument("--seed", type=int, default=1, help="seed of the states (sample_states)")
    args = ap.parse_args()
    model = auv_dgm.load(args.model)
    states = auv_dgm.sample_states(args.count, seed=args.seed)
    for fast, name in ((False, "f64 query path (plan's control)"), (True, "f32 lane engine (fast=True)")):
        # Warm-up: thread pool, caches, the lane layout.
        model.control(0.5, states, fast=fast)
        model._time_control(0.5, states, repeats=2, fast=fast)
        py, rust = [], []
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            model.control(0.5, states, fast=fast)
            py.append(time.perf_counter() - t0)
            rust.extend(model._time_control(0.5, states, repeats=1, fast=fast))
        mp, mr = statistics.median(py), statistics.median(rust)
        print(f"{args.count} control queries, {name}, {args.rounds} alternating rounds:")
        print(f"  Rust   (inside the engine): median {mr * 1e3:.3f} ms, min {min(rust) * 1e3:.3f} ms")
        print(f"  Python (Model.control):     median {mp * 1e3:.3f} ms, min {min(py) * 1e3:.3f} ms")
        print(f"  ratio Python / Rust: median {mp / mr:.3f}, min {min(py) / min(rust):.3f}")

if __name__ == "__main__":
    main()
