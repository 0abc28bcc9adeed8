#!/bin/bash
# Scaling of the training step (issue #4, point 3): time per point from N = 2,000 to 50,000 on
# 2 threads, the 1- vs 2-thread speed-up at N = 10,000, and peak memory against N (each run in
# its own process, so "peak memory" is that N's). The machine is shared and noisy, so the sizes
# run in interleaved rounds and each figure is the median over rounds of the per-run median.
# Prints a Markdown table.
# usage: scripts/scaling.sh [STEPS] [ROUNDS]
set -eu
steps=${1:-9}
rounds=${2:-5}
BIN=${BIN:-$(cd "$(dirname "$0")/.." && pwd)/target/release/auv-dgm}
sizes="2000 5000 10000 20000 50000"
tmp=$(mktemp -d)
for r in $(seq $rounds); do
  for n in $sizes; do
    s=$steps; [ $n -ge 50000 ] && s=$(( (steps + 2) / 3 ))
    $BIN --threads 2 bench --points $n --steps $s >> $tmp/t2_$n
  done
  $BIN --threads 1 bench --points 10000 --steps $steps >> $tmp/t1_10000
done
med() { sed -n 's/.*median \([0-9.]*\) s\/step.*/\1/p' "$1" | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
mem() { sed -n 's/.*peak memory \([0-9]*\) MiB.*/\1/p' "$1" | sort -g | tail -1; }
ref=$(med $tmp/t2_10000)
echo "| N (interior = terminal) | threads | median s/step | us per point pair | per point vs N = 10,000 | peak memory MiB |"
echo "|---|---|---|---|---|---|"
for n in $sizes; do
  awk -v n=$n -v m=$(med $tmp/t2_$n) -v r=$ref -v mem=$(mem $tmp/t2_$n) \
    'BEGIN { printf "| %d | 2 | %.4f | %.2f | %.2f | %s |\n", n, m, m / n * 1e6, (m / n) / (r / 10000), mem }'
done
one=$(med $tmp/t1_10000)
awk -v m=$one -v r=$ref -v mem=$(mem $tmp/t1_10000) \
  'BEGIN { printf "| 10000 | 1 | %.4f | %.2f | %.2f | %s |\n", m, m / 10000 * 1e6, m / r, mem }'
awk -v a=$one -v b=$ref -v k=$rounds 'BEGIN { printf "\n2-thread speed-up at N = 10,000: %.2fx (1 thread %.4f s, 2 threads %.4f s; medians of %d rounds)\n", a / b, a, b, k }'
rm -rf $tmp
