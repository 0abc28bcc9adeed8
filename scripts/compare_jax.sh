#!/usr/bin/env bash
# Our training step against the JAX peer (shared/peer/jax_dgm_step.py), same machine, same batch,
# run alternately A B A B; prints both medians and their ratio.
# Usage: scripts/compare_jax.sh [points] [rounds]   (needs python3 with jax[cpu], optax, numpy:
#   python3 -m venv /tmp/jaxenv && /tmp/jaxenv/bin/pip install "jax[cpu]" optax numpy; PY=/tmp/jaxenv/bin/python)
set -euo pipefail
cd "$(dirname "$0")/.."
points=${1:-10000}
rounds=${2:-3}
py=${PY:-/tmp/jaxenv/bin/python}
peer=${PEER:-../shared/peer/jax_dgm_step.py}
cargo build --release -q
ours=(); jax=()
for r in $(seq "$rounds"); do
  o=$(target/release/auv-dgm bench --points "$points" --steps 10 | sed -n 's/.*median \([0-9.]*\) s\/step.*/\1/p')
  j=$("$py" "$peer" swirl "$points" 10 | sed -n 's/.*median \([0-9.]*\) s\/step.*/\1/p')
  echo "round $r: ours $o s/step, jax $j s/step"
  ours+=("$o"); jax+=("$j")
done
python3 - "${ours[*]}" "${jax[*]}" <<'PY'
import statistics, sys
o = [float(v) for v in sys.argv[1].split()]; j = [float(v) for v in sys.argv[2].split()]
mo, mj = statistics.median(o), statistics.median(j)
print(f"median ours {mo:.4f} s/step, median jax {mj:.4f} s/step, ratio ours/jax {mo/mj:.3f}")
PY
