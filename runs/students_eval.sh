#!/usr/bin/env bash
# Collect each student run into results/students/NAME (last checkpoint, metrics.csv, config.json, curves)
# and evaluate it at levels 0, 3 and 6 (140 robots, 20 s, the tile protocol) with its real depth. The zero-action
# reference is evaluated once, with the first student (ZERO_ACTION=0: not at all). The VMTS student is also evaluated with its camera
# blinded (--depth far) and seeing flat ground (--depth flat). VMTS_SRC=path/to/src runs a frozen copy of the code.
set -eu
cd "$(dirname "$0")/.."
. runs/lib.sh
first=${ZERO_ACTION:-1}  # 0: no zero-action reference (already evaluated with another student)
for name in ${NAMES:-vmts_student vmts_student_no_bt vmts_student_no_moe ts_student}; do
  run=$(ls -d runs/logs/"$name"/*/ | tail -1)
  last=$(newest "$run")
  out=results/students/$name
  mkdir -p "$out"
  rm -f "$out"/model_*.pt
  cp "$last" "$run/metrics.csv" "$run/config.json" "$out/"
  ckpt="$out/$(basename "$last")"
  vmts plot --run "$out" > /dev/null
  for L in 0 3 6; do
    zero=--no-zero-action-baseline
    [ "$first" = 1 ] && zero=--zero-action-baseline
    vmts eval --checkpoint "$ckpt" --num-envs 140 --terrain-level "$L" $zero --output "$out/eval_level$L.json" > /dev/null
  done
  first=0
  if [ "$name" = vmts_student ]; then
    for L in 0 6; do
      for mode in far flat; do
        vmts eval --checkpoint "$ckpt" --num-envs 140 --terrain-level "$L" --depth "$mode" \
          --no-zero-action-baseline --output "$out/eval_level${L}_${mode}_depth.json" > /dev/null
      done
    done
  fi
done
