#!/usr/bin/env bash
# Collect a student run into results/students/NAME and evaluate it at levels 0 and 6 with its real depth
# and with the depth replaced by the far clip (does the student use its camera?).
set -eu
cd "$(dirname "$0")/.."
. runs/lib.sh
name=${1:-vmts_student}
run=$(ls -d runs/logs/$name/*/ | tail -1)
last=$(newest "$run")
out=results/students/$name
mkdir -p "$out"
cp "$last" "$run/metrics.csv" "$run/config.json" "$out/"
ckpt="$out/$(basename "$last")"
.venv/bin/vmts plot --run "$out"
for L in 0 6; do
  .venv/bin/vmts eval --checkpoint "$ckpt" --num-envs 140 --terrain-level "$L" --output "$out/eval_level$L.json" > /dev/null
  .venv/bin/vmts eval --checkpoint "$ckpt" --num-envs 140 --terrain-level "$L" --depth far \
    --no-zero-action-baseline --output "$out/eval_level${L}_far_depth.json" > /dev/null
done
