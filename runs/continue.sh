#!/usr/bin/env bash
# Continue the committed teacher comparison with --resume: each method from its committed checkpoint
# in results/teachers/NAME to N (1400) iterations in total, one after the other (one run owns the 2
# cores). The runs write into runs/logs/NAME/resumed/; runs/finish.sh NAME... collects them.
# VMTS_SRC=path/to/src runs a frozen copy of the code (so that editing the tree cannot touch a queue).
set -u
cd "$(dirname "$0")/.."
. runs/lib.sh
N=${N:-1400}
for name in ${NAMES:-vmts_teacher ts_teacher blind}; do
  src=results/teachers/$name
  ckpt=$(newest "$src")
  dst=runs/logs/$name/resumed
  mkdir -p "$dst"
  [ -e "$dst/$(basename "$ckpt")" ] || cp "$ckpt" "$src/metrics.csv" "$src/config.json" "$dst/"
  last=$(newest "$dst")
  vmts train --resume "$last" --max-iterations "$N" --max-minutes 0 > "runs/$name.resume.log" 2>&1
done
