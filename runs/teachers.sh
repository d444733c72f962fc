#!/usr/bin/env bash
# The teacher comparison: three methods, the paper reward table, N (700) iterations each, then the
# TS teacher with the compact CPU reward set for the same budget. Sequential: one run owns the 2 cores.
set -u
cd "$(dirname "$0")/.."
N=${N:-700}
run() {  # name, extra args
  name=$1; shift
  .venv/bin/vmts train --preset cpu_terrain --max-iterations "$N" --max-minutes 0 --log-root runs/logs \
    --experiment "$name" "$@" > "runs/$name.log" 2>&1
}
run vmts_teacher --method vmts_teacher
run ts_teacher --method ts_teacher
run blind --method blind
run ts_teacher_cpu_rewards --method ts_teacher --env.rewards.reward-set cpu
