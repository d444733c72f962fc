#!/usr/bin/env bash
# One teacher of the training recipe (docs/recipe.md): train METHOD on the curriculum for MINUTES of wall
# time in all (going on with --resume from the newest checkpoint of its run folder, across sittings),
# then evaluate it with the paper's protocol. Outputs in OUT (results/teachers/recipe/METHOD).
#   METHOD=ts_teacher MINUTES=120 experiments/background.sh ts_teacher experiments/recipe.sh
# A student: TEACHER names the checkpoint it distils (outputs in results/students/recipe/METHOD).
#   METHOD=vmts_student TEACHER=results/teachers/recipe/vmts_teacher/model_2731.pt MINUTES=60 \
#     experiments/background.sh vmts_student experiments/recipe.sh
# INIT: a fine-tune instead, starting from that checkpoint's networks and settings (`vmts train --init-from`;
# a student goes on distilling from its own teacher); give it its OUT and EXPERIMENT.
#   INIT=results/students/recipe/vmts_student/model_1742.pt MINUTES=60 OUT=results/students/recipe/vmts_student_120 \
#     EXPERIMENT=vmts_student_120 experiments/background.sh vmts_student_120 experiments/recipe.sh
# ARGS: more flags of the first sitting's `vmts train` (a variant: give it its own OUT and EXPERIMENT).
#   METHOD=vmts_student TEACHER=... ARGS="--student.num-learning-epochs 2" \
#     OUT=results/students/recipe/vmts_student_e2 EXPERIMENT=vmts_student_e2 \
#     experiments/background.sh vmts_student_e2 experiments/recipe.sh
# ITERATIONS: train to that many iterations instead of for MINUTES (a run given another's samples on a
# machine of another speed); sittings stopped early go on to it.
#   ITERATIONS=1290 ARGS="--env.seed 1" OUT=... EXPERIMENT=... experiments/background.sh ... experiments/recipe.sh
# EVAL=0: train and plot only (the evaluation is then another command's, e.g. on other worlds).
set -eu
cd "$(dirname "$0")/.."
METHOD=${METHOD:-vmts_teacher}
ITERATIONS=${ITERATIONS:-}
case $ITERATIONS in
  "") MINUTES=${MINUTES:-120} ;;
  *[!0-9]* | 0*) echo "recipe.sh: ITERATIONS must be a positive whole number, got '$ITERATIONS'" >&2; exit 2 ;;
  *) MINUTES=0 ;; # every sitting goes on to ITERATIONS, however long it takes
esac
TEACHER=${TEACHER:-}
INIT=${INIT:-}
EXPERIMENT=${EXPERIMENT:-$METHOD}
read -r -a EXTRA <<< "${ARGS:-}"
if [ -n "$INIT" ]; then
  OUT=${OUT:?INIT needs OUT, the results folder of the fine-tune}
  START=(--init-from "$INIT")
elif [ -n "$TEACHER" ]; then
  OUT=${OUT:-results/students/recipe/$METHOD}
  START=(--method "$METHOD" --teacher "$TEACHER")
else
  OUT=${OUT:-results/teachers/recipe/$METHOD}
  START=(--preset cpu_terrain --method "$METHOD")
fi
VMTS=${VMTS:-vmts}
newest() { ls "$OUT"/model_*.pt 2> /dev/null | sed 's/.*model_\([0-9]*\)\.pt$/\1 &/' | sort -n | tail -1 | cut -d' ' -f2; }
last=$(newest)
if [ -z "$last" ]; then
  before=$(ls -d logs/recipe/"$EXPERIMENT"/*/ 2> /dev/null || true)
  status=0
  $VMTS train "${START[@]}" ${EXTRA[@]+"${EXTRA[@]}"} --max-iterations "${ITERATIONS:-100000}" --max-minutes "$MINUTES" \
    --log-root logs/recipe --experiment "$EXPERIMENT" || status=$?
  # a run stopped by a signal (experiments/stop.sh: 143; Ctrl-C: 130; SIGHUP: 129) is kept, and the next
  # sitting resumes it; any other failure ends here
  case $status in 0 | 129 | 130 | 143) ;; *) exit "$status" ;; esac
  run=$( (ls -d logs/recipe/"$EXPERIMENT"/*/ 2> /dev/null || true) | grep -vxF "$before" | tail -1 || true)
  [ -n "$run" ] || { echo "recipe.sh: the training made no run folder under logs/recipe/$EXPERIMENT" >&2; exit 1; }
  mkdir -p "$OUT"
  cp -r "$run"/* "$OUT"/
  [ "$status" = 0 ] || exit "$status"
elif [ -n "$ITERATIONS" ]; then
  reached=$(basename "$last" .pt | sed 's/model_//')
  if [ "$reached" -lt "$ITERATIONS" ]; then
    $VMTS train --resume "$last" --max-iterations "$ITERATIONS" --max-minutes 0
  fi
else
  # the minutes left: the run's own clock is the last wall_s of its metrics.csv
  spent=$(python3 -c "
import csv, gzip, sys
from pathlib import Path
p = Path(sys.argv[1]) / 'metrics.csv'
f = open(p) if p.is_file() else gzip.open(str(p) + '.gz', 'rt')
print(list(csv.DictReader(f))[-1]['wall_s'])" "$OUT")
  left=$(python3 -c "print(round($MINUTES - $spent / 60, 2))")
  if python3 -c "import sys; sys.exit(0 if $left > 0.5 else 1)"; then
    $VMTS train --resume "$last" --max-iterations 100000 --max-minutes "$left"
  fi
fi
last=$(newest)
$VMTS plot --run "$OUT"
[ "${EVAL:-1}" = 0 ] && exit 0
$VMTS eval --checkpoint "$last" --protocol paper --output "$OUT/eval_paper.json"
