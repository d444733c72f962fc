#!/usr/bin/env bash
# The Barlow Twins weight beta by measurement: the VMTS student distilled for N iterations (150) with
# each beta of BETAS (0.25), one run after the other, into runs/logs/bt_sweep_<beta>/. The beta = 0 point is
# vmts_student_no_bt and the default (0.05) point is vmts_student, whose first N iterations compare.
set -u
cd "$(dirname "$0")/.."
. runs/lib.sh
N=${N:-150}
for beta in ${BETAS:-0.25}; do
  vmts train --method vmts_student --teacher "$(newest results/teachers/vmts_teacher)" --student.bt-coef "$beta" \
    --max-iterations "$N" --max-minutes 0 --log-root runs/logs --experiment "bt_sweep_$beta" >> "runs/bt_sweep_$beta.log" 2>&1
done
