#!/usr/bin/env bash
# Stop runs/teacher_variant.sh with SIGTERM (the training saves a checkpoint and exits), then keep only
# the newest checkpoint of its run folder, which is what gets committed.
set -u
cd "$(dirname "$0")/.."
. runs/lib.sh
stop_matching "vmts.cli import main.*vmts_teacher_promote3m"
for run in results/teachers/vmts_teacher_promote3m/run/*/; do keep_newest "$run"; done
git status --short -- results/teachers/vmts_teacher_promote3m
