#!/usr/bin/env bash
# #8's curriculum variant: the VMTS teacher of the reproduction (N = 1000 iterations of 1024 robots,
# the paper's rewards) with robots promoted at 3 m instead of half a tile; then the level-6 survival
# of it and of the reproduction's teacher (same budget, shared setup), evaluated alike, 3 seeds.
# Resumable within a session (run it again after a stop: it goes on from the newest checkpoint in
# runs/logs, which is not committed); about 65 + 15 min on 2 cores. Outputs: results/teachers/vmts_teacher_promote3m/
set -eu
cd "$(dirname "$0")/.."
. runs/lib.sh
N=${N:-1000}
name=vmts_teacher_promote3m
out=results/teachers/$name
mkdir -p runs/logs "$out"
run=$(ls -d runs/logs/$name/*/ 2> /dev/null | tail -1 || true)
last=$([ -n "$run" ] && newest "$run" || true)
if [ -z "$last" ]; then
  vmts train --preset cpu_terrain --method vmts_teacher --env.terrain.promote-distance-m 3 \
    --max-iterations "$N" --max-minutes 0 --log-root runs/logs --experiment $name >> runs/logs/$name.log 2>&1
elif [ "$(basename "$last")" != "model_$N.pt" ]; then
  vmts train --resume "$last" --max-iterations "$N" --max-minutes 0 >> runs/logs/$name.log 2>&1
fi
run=$(ls -d runs/logs/$name/*/ | tail -1)
cp "$(newest "$run")" "$run/metrics.csv" "$run/config.json" "$out/"
.venv/bin/vmts plot --run "$out" >> runs/logs/$name.log 2>&1
(cd benchmarks && ../.venv/bin/python survival_by_iteration.py \
  --checkpoints ../results/paper/runs/vmts_teacher/model_1000.pt "../$out/model_$N.pt" \
  --level 6 --envs 140 --seeds 3 --out "../$out/survival_level6.json") >> runs/logs/$name.log 2>&1
