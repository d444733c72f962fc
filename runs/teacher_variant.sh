#!/usr/bin/env bash
# #8's curriculum variant: the VMTS teacher of the reproduction (N = 1000 iterations of 1024 robots,
# the paper's rewards) with robots promoted at 3 m instead of half a tile; then the level-6 survival
# of it and of the reproduction's teacher (same budget, shared setup), evaluated alike, 3 seeds.
# About 65 + 15 min on 2 cores, in the background on a frozen copy of HEAD (log runs/logs/$name.log).
# Resumable across sessions: its run folder is results/teachers/$name/run/<timestamp>/ (commit it after
# runs/teacher_variant_stop.sh, which keeps only the newest checkpoint); run this again to go on.
set -eu
cd "$(dirname "$0")/.."
. runs/lib.sh
if [ "${1:-}" != "--here" ]; then
  in_background "$0" runs/logs/vmts_teacher_promote3m.log
  exit 0
fi
N=${N:-1000}
name=vmts_teacher_promote3m
out=results/teachers/$name
run=$(ls -d "$out"/run/*/ 2> /dev/null | tail -1 || true)
last=$([ -n "$run" ] && newest "$run" || true)
if [ -z "$last" ]; then
  vmts train --preset cpu_terrain --method vmts_teacher --env.terrain.promote-distance-m 3 \
    --max-iterations "$N" --max-minutes 0 --log-root "$out" --experiment run
elif [ "$(basename "$last")" != "model_$N.pt" ]; then
  vmts train --resume "$last" --max-iterations "$N" --max-minutes 0
fi
run=$(ls -d "$out"/run/*/ | tail -1)
vmts plot --run "$run"
(cd benchmarks && ../.venv/bin/python survival_by_iteration.py \
  --checkpoints ../results/paper/runs/vmts_teacher/model_1000.pt "../${run}model_$N.pt" \
  --level 6 --envs 140 --seeds 3 --out "../$out/survival_level6.json")
echo "done: $out/survival_level6.json"
