#!/usr/bin/env bash
# Stop the background reproduction (runs/reproduce.sh) with SIGTERM: a running training saves a
# checkpoint and exits; then keep only the newest checkpoint of each run folder (what gets committed).
set -u
cd "$(dirname "$0")/.."
. runs/lib.sh
RESULTS=${RESULTS:-results/paper}
stop_matching "vmts.cli import main.*reproduce.*--results $RESULTS"  # (a background job ignores SIGINT outside training)
for run in "$RESULTS"/runs/*/; do keep_newest "$run"; done
git status --short -- "$RESULTS" 2> /dev/null || ls -R "$RESULTS"/runs
