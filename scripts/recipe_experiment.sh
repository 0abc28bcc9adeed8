#!/bin/bash
# One recipe experiment (docs/recipes.md): train with a TOML overlay on one thread, evaluate on
# 200 fresh states (seed 7, never the reference states), append one line to $EXP/results.txt.
# usage: scripts/recipe_experiment.sh NAME DISTURBANCE 'TOML text with \n'
set -u
name=$1; dist=$2; cfg=$3
EXP=${EXP:-/tmp/exp}
BIN=${BIN:-$(cd "$(dirname "$0")/.." && pwd)/target/release/auv-dgm}
mkdir -p $EXP
[ -f $EXP/states200.csv ] || $BIN sample-states --count 200 --seed 7 --out $EXP/states200.csv
d=$EXP/$name-$dist
rm -rf $d; mkdir -p $d
printf "%b" "$cfg" > $d/cfg.toml
start=$(date +%s)
$BIN --threads 1 train --disturbance $dist --config $d/cfg.toml --out $d/run --quiet > $d/train.log 2>&1
$BIN evaluate --model $d/run/model.safetensors --initial-states $EXP/states200.csv --json $d/eval.json > $d/eval.log 2>&1
end=$(date +%s)
echo "$name $dist $((end-start))s $(tail -1 $d/train.log | cut -c1-60) | $(tr '\n' ' ' < $d/eval.log)" >> $EXP/results.txt
