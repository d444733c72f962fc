#!/usr/bin/env bash
# The bad-input survey of the hardening issue: each case through the CLI, its exit code, the number of
# stderr lines and the last one, and any file it changed in a scratch folder.
# usage: benchmarks/bad_input_survey.sh [SRC [OUT]]   (SRC: the vmts source tree to run, default ./src;
#        SKIP="case ..." leaves cases out, e.g. the sizes that exhaust memory on code before the fix)
REPO=$(cd "$(dirname "$0")/.." && pwd); SRC=${1:-$REPO/src}; OUT=${2:-$REPO/results/hardening/bad_input_after.txt}
PY=$REPO/.venv/bin/python
W=$(mktemp -d); cd $W
cp $REPO/results/teachers/blind/model_1400.pt ck.pt; cp $REPO/results/flat_blind/model_2609.pt flat.pt; touch afile; mkdir -p badrun; printf "iteration,wall_s\n1,abc\n" > badrun/metrics.csv
mkdir -p run; cp $REPO/results/teachers/blind/config.json run/config.json; cp ck.pt run/model_700.pt
vm() { timeout 300 $PY -c "import sys; sys.path.insert(0, '$SRC'); from vmts.cli import main; sys.exit(main())" "$@"; }
run() { name=$1; shift; out=$(vm "$@" 2>&1 >/dev/null); rc=$?; n=$(printf "%s" "$out" | grep -c .); last=$(printf "%s" "$out" | grep . | tail -1 | cut -c1-160); echo "$name | rc=$rc | lines=$n | $last"; }
snap() { find $W -printf "%p %s %T@\n" | sort; }
check() { after=$(snap); if [ "$before" != "$after" ]; then echo "   files changed: $(diff <(echo "$before") <(echo "$after") | grep '^[<>]' | head -3 | tr '\n' ' ')"; fi; }
for c in \
 "eval_output_onto_ckpt|eval --checkpoint ck.pt --output run/model_700.pt --num-envs 2 --duration-s 0.1 --terrain-level 0" \
 "eval_output_onto_config|eval --checkpoint ck.pt --output run/config.json --num-envs 2 --duration-s 0.1 --terrain-level 0" \
 "plot_output_onto_csv|plot --run badrun --output badrun/metrics.csv" \
 "resume_other_size|train --resume ck.pt --actor-hidden-dims 64 64 --max-iterations 701" \
 "logroot_under_file|train --preset smoke --log-root afile/x" \
 "eval_output_under_file|eval --checkpoint ck.pt --output afile/x.json --num-envs 2 --duration-s 0.1" \
 "train_device_cuda|train --preset smoke --device cuda --log-root logs1" \
 "eval_duration_inf|eval --checkpoint ck.pt --duration-s inf --num-envs 2" \
 "play_fps_0|play --fps 0 --output p.mp4" \
 "terrain_resolution_0|terrain --resolution-m 0 --output t.png" \
 "max_init_level_50|train --preset smoke --env.terrain.kind curriculum --env.terrain.max-init-level 50 --log-root logs2 --max-iterations 1" \
 "eval_level_minus5|eval --checkpoint ck.pt --terrain-level -5 --num-envs 2 --duration-s 0.1" \
 "eval_level_on_flat|eval --checkpoint flat.pt --terrain-level 3 --num-envs 2 --duration-s 0.1" \
 "terrain_kind_bogus|terrain --terrain.kind bogus --output t.png" \
 "terrain_perspective_99|terrain --perspective-level 99 --output t2.png --terrain.num-levels 2 --terrain.num-cols 7" \
 "play_command_nan|play --command nan 0 0 --output p.mp4 --duration-s 0.2" \
 "play_output_avi|play --output x.avi --duration-s 0.2" \
 "play_duration_minus1|play --duration-s -1 --output p.mp4" \
 "play_width_0|play --width 0 --output p.mp4 --duration-s 0.2" \
 "depth_duration_0|depth --duration-s 0 --output d.mp4" \
 "depth_height_0|depth --height 0 --output d.mp4 --duration-s 0.2" \
 "plot_bad_csv|plot --run badrun" \
 "checkpoint_is_folder|eval --checkpoint run --num-envs 2" \
 "train_num_envs_1e8|train --preset smoke --env.num-envs 100000000 --log-root logs3" \
 "eval_num_envs_1e8|eval --checkpoint ck.pt --num-envs 100000000" \
 "terrain_num_levels_1e6|terrain --terrain.num-levels 1000000 --output t3.png" \
 ; do name=${c%%|*}; args=${c#*|}; if [[ " ${SKIP:-} " == *" $name "* ]]; then echo "$name | not run (see the issue's report)"; continue; fi; before=$(snap); run $name $args; check; done > $OUT 2>&1
echo "leftover folders: $(ls -d logs* 2>/dev/null | tr '\n' ' ')" >> $OUT
ls MUJOCO_LOG.TXT >> $OUT 2>/dev/null
