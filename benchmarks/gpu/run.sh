#!/usr/bin/env bash
# The GPU check, on the GPU machine: every call of the kit runs this same script.
#
#   bash benchmarks/gpu/run.sh                 # on the GPU machine (prepare.sh prints the calls)
#   bash benchmarks/gpu/run.sh --cpu-device    # rehearsal here: the same stages on Warp's CPU device, tiny sizes
#
# A call first files the part of the packed wheels it carried (.gpu/call_<k>/) under $VMTS_GPU_STATE,
# which stays on the machine while it is warm. Until every part has arrived it stops there. The call
# that completes the set unpacks the wheels and runs, each stage under its own time limit (under 8 min
# together): the CUDA tests (pytest -m cuda), benchmarks/gpu.py at 1024/4096/8192 robots, and 3 minutes of
# `vmts train --preset gpu --method blind` on flat ground. Every figure lands in $OUT as JSON, with the log.
set -uo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-python3}
OUT=${OUT:-$(mktemp -d /tmp/vmts_gpu_out.XXXX)}
STATE=${VMTS_GPU_STATE:-/tmp/vmts_gpu}
mkdir -p "$OUT" "$STATE"
exec > >(tee -a "$OUT/log.txt") 2>&1

if [[ "${1:-}" == "--cpu-device" ]]; then
  DEVICE=cpu SIZES="8" BENCH_S=0.3 BUDGET_S=60 TEST_T=600 BENCH_T=300 TRAIN_T=300
  TRAIN_ARGS=(--max-iterations 2 --num-steps-per-env 4 --env.num-envs 16)
  export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"
elif [[ $# -eq 0 ]]; then
  DEVICE=cuda SIZES="1024 4096 8192" BENCH_S=3 BUDGET_S=100 TEST_T=100 BENCH_T=140 TRAIN_T=210
  TRAIN_ARGS=(--max-minutes 3)
  mkdir -p "$STATE/parts"
  for d in .gpu/call_*; do
    [[ -d "$d" ]] && cp -f "$d"/* "$STATE/parts/" && echo "filed $(ls "$d" | grep part_) under $STATE/parts"
  done
  if [[ ! -f "$STATE/site/.unpacked" ]]; then
    if ! "$PY" benchmarks/gpu/bundle.py unpack --parts "$STATE/parts" --site "$STATE/site"; then
      echo "waiting for the other parts: make the next call now (a warm machine is given back 30 s after a call)"
      exit 0
    fi
    touch "$STATE/site/.unpacked"
  fi
  export PYTHONPATH="$STATE/site:$PWD/src"
else
  echo "usage: bash benchmarks/gpu/run.sh [--cpu-device]" >&2
  exit 2
fi
export PYTHONUNBUFFERED=1 VMTS_TEST_DEVICE=$DEVICE
status=0
stage() {  # name, time limit (s), command...
  local name=$1 limit=$2 t0=$SECONDS
  shift 2
  echo "=== $name (limit ${limit} s)"
  timeout --kill-after=10 "$limit" "$@"
  local rc=$?
  echo "=== $name: exit $rc after $((SECONDS - t0)) s"
  [[ $rc -eq 0 ]] || status=1
}

stage versions 30 "$PY" benchmarks/gpu/report.py versions "$OUT/versions.json"
stage cuda_tests "$TEST_T" "$PY" -m pytest -m cuda -p no:cacheprovider -q -o addopts="" \
  --junitxml="$STATE/cuda_tests.xml" tests/test_gpu.py
[[ -f "$STATE/cuda_tests.xml" ]] && "$PY" benchmarks/gpu/report.py junit "$STATE/cuda_tests.xml" "$OUT/cuda_tests.json"
# shellcheck disable=SC2086  # SIZES is a list
stage gpu_bench "$BENCH_T" "$PY" benchmarks/gpu.py --device "$DEVICE" --sizes $SIZES --seconds "$BENCH_S" \
  --budget-s "$BUDGET_S" --out "$OUT/gpu_bench.json"
rm -rf "$STATE/runs"
stage train "$TRAIN_T" "$PY" -m vmts.cli train --preset gpu --method blind --device "$DEVICE" \
  --env.terrain.kind flat --log-root "$STATE/runs" "${TRAIN_ARGS[@]}"
"$PY" benchmarks/gpu/report.py train "$STATE/runs" "$OUT/train.json" || status=1
echo "results in $OUT: $(ls "$OUT" | tr '\n' ' ')"
exit $status
