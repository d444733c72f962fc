#!/usr/bin/env bash
# #8's CPU-budget recipe for the VMTS teacher: 512 robots instead of 1024, promoted at 3 m, 90 min of
# wall time on 2 cores (about 1900 iterations); then its level-6 survival (3 seeds of 140 robots), its
# level-6 eval JSON per terrain type and the fall-cause table. In the background on a frozen copy of HEAD
# (log runs/logs/vmts_teacher_promote3m_e512.log). Resumable: run it again to go on from the newest
# checkpoint of results/teachers/vmts_teacher_promote3m_e512/run/<timestamp>/ until 90 min in all.
set -eu
cd "$(dirname "$0")/.."
. runs/lib.sh
if [ "${1:-}" != "--here" ]; then
  in_background "$0" runs/logs/vmts_teacher_promote3m_e512.log
  exit 0
fi
MINUTES=${MINUTES:-90}
name=vmts_teacher_promote3m_e512
out=results/teachers/$name
run=$(ls -d "$out"/run/*/ 2> /dev/null | tail -1 || true)
last=$([ -n "$run" ] && newest "$run" || true)
if [ -z "$last" ]; then
  vmts train --preset cpu_terrain --method vmts_teacher --env.terrain.promote-distance-m 3 --env.num-envs 512 \
    --max-iterations 100000 --max-minutes "$MINUTES" --log-root "$out" --experiment run
else
  # the minutes left of the budget: the run's wall time so far is the last wall_s of its metrics.csv
  spent=$(tail -1 "${run}metrics.csv" | cut -d, -f2)
  left=$(.venv/bin/python -c "print(round($MINUTES - $spent / 60, 2))")
  if .venv/bin/python -c "import sys; sys.exit(0 if $left > 0.5 else 1)"; then
    vmts train --resume "$last" --max-iterations 100000 --max-minutes "$left"
  fi
fi
run=$(ls -d "$out"/run/*/ | tail -1)
last=$(newest "$run")
vmts plot --run "$run"
(cd benchmarks && ../.venv/bin/python survival_by_iteration.py --checkpoints "../$last" \
  --level 6 --envs 140 --seeds 3 --out "../$out/survival_level6.json")
vmts eval --checkpoint "$last" --terrain-level 6 --num-envs 140 --num-seeds 3 \
  --output "results/teachers/fall_causes/${name}_level6.json"
.venv/bin/python benchmarks/fall_causes.py --evals results/teachers/fall_causes/*_level6.json \
  --out results/teachers/fall_causes/table.md
echo "done: $out"
