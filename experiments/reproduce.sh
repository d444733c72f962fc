#!/usr/bin/env bash
# The paper's comparison on the CPU (vmts reproduce --preset cpu) in the background; run it again to go on
# (finished stages are never re-run), experiments/stop.sh reproduce to stop with a checkpoint.
# PRESET (cpu) and RESULTS (results/paper_v2) pick another reproduction (results/paper: the first, N = 1000).
set -eu
cd "$(dirname "$0")/.."
exec experiments/background.sh reproduce "${VMTS:-vmts}" reproduce --preset "${PRESET:-cpu}" --results "${RESULTS:-results/paper_v2}"
