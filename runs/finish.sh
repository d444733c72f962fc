#!/usr/bin/env bash
# Collect the teacher comparison into results/teachers/: last checkpoint, metrics, config, curves, eval JSON.
set -eu
cd "$(dirname "$0")/.."
. runs/lib.sh
for name in "$@"; do
  run=$(ls -d runs/logs/$name/*/ | tail -1)
  last=$(newest "$run")
  out=results/teachers/$name
  mkdir -p "$out"
  cp "$last" "$run/metrics.csv" "$run/config.json" "$out/"
  ckpt="$out/$(basename "$last")"
  .venv/bin/vmts plot --run "$out"
  for L in 0 3 6; do
    .venv/bin/vmts eval --checkpoint "$ckpt" --num-envs 140 --terrain-level "$L" --output "$out/eval_level$L.json" > /dev/null
  done
done
