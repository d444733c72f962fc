#!/usr/bin/env bash
# Stop the background reproduction (runs/reproduce.sh) with SIGTERM: a running training saves a
# checkpoint and exits; then keep only the newest checkpoint of each run folder (what gets committed).
set -u
cd "$(dirname "$0")/.."
RESULTS=${RESULTS:-results/paper}
pids=$(pgrep -f "vmts.cli import main.*reproduce.*--results $RESULTS" || true)
for pid in $pids; do kill -TERM "$pid"; done  # (a background job ignores SIGINT outside training)
for pid in $pids; do while kill -0 "$pid" 2> /dev/null; do sleep 2; done; done
for run in "$RESULTS"/runs/*/; do
  ls "$run"model_*.pt > /dev/null 2>&1 || continue
  keep=$(ls "$run"model_*.pt | sed 's/.*model_\([0-9]*\)\.pt$/\1 &/' | sort -n | tail -1 | cut -d' ' -f2)
  for ckpt in "$run"model_*.pt; do [ "$ckpt" = "$keep" ] || rm "$ckpt"; done
done
git status --short -- "$RESULTS" 2> /dev/null || ls -R "$RESULTS"/runs
