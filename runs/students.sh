#!/usr/bin/env bash
# The paper's four students, each distilled from the committed teacher of its kind for N iterations
# (256 robots with the depth camera, 24 steps each), one after the other (one run owns the 2 cores).
# A run that was cut goes on from its last checkpoint (--resume). Collect with runs/student_probe.sh NAME.
# VMTS_SRC=path/to/src runs a frozen copy of the code (see runs/lib.sh).
set -u
cd "$(dirname "$0")/.."
. runs/lib.sh
N=${N:-300}
for pair in ${PAIRS:-vmts_student:vmts_teacher vmts_student_no_bt:vmts_teacher vmts_student_no_moe:ts_teacher ts_student:ts_teacher}; do
  name=${pair%%:*}
  run=$(ls -d runs/logs/"$name"/*/ 2>/dev/null | tail -1)
  if [ -n "$run" ] && [ -n "$(newest "$run")" ]; then
    vmts train --resume "$(newest "$run")" --max-iterations "$N" --max-minutes 0 >> "runs/$name.log" 2>&1
  else
    vmts train --method "$name" --teacher "$(newest "results/teachers/${pair##*:}")" \
      --max-iterations "$N" --max-minutes 0 --log-root runs/logs --experiment "$name" >> "runs/$name.log" 2>&1
  fi
done
