#!/usr/bin/env bash
# Stop runs/teacher_variant.sh with SIGTERM (the training saves a checkpoint and exits), then keep only
# the newest checkpoint of its run folder, which is what gets committed.
set -u
cd "$(dirname "$0")/.."
. runs/lib.sh
pids=$(pgrep -f "vmts.cli import main.*vmts_teacher_promote3m" || true)
for pid in $pids; do kill -TERM "$pid"; done
for pid in $pids; do while kill -0 "$pid" 2> /dev/null; do sleep 2; done; done
for run in results/teachers/vmts_teacher_promote3m/run/*/; do
  keep=$(newest "$run")
  [ -n "$keep" ] || continue
  for ckpt in "$run"model_*.pt; do [ "$(basename "$ckpt")" = "$(basename "$keep")" ] || rm "$ckpt"; done
done
git status --short -- results/teachers/vmts_teacher_promote3m
