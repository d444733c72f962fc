#!/usr/bin/env bash
# Run (or go on with) the CPU reproduction in the background, on a frozen copy of the code at HEAD
# (so that editing the tree cannot touch the running stages); log in runs/logs/reproduce_<preset>.log.
# PRESET (cpu) and RESULTS (results/paper) pick another reproduction.
# Stop it with runs/reproduce_stop.sh: the running training saves a checkpoint, and the next call
# goes on from it (finished stages are never re-run).
set -eu
cd "$(dirname "$0")/.."
. runs/lib.sh
frozen=$(frozen_copy)
mkdir -p runs/logs
nohup bash -c ". runs/lib.sh; VMTS_SRC=$frozen/src vmts reproduce --preset ${PRESET:-cpu} --results ${RESULTS:-results/paper}" \
  >> "runs/logs/reproduce_${PRESET:-cpu}.log" 2>&1 &
echo "started: pid $! on $frozen; log runs/logs/reproduce_${PRESET:-cpu}.log"
