# Shell helpers of the run scripts (sourced).
# newest DIR: the model_<N>.pt of DIR with the largest N (numerically), or nothing (DIR/ or DIR alike).
newest() { ls "${1%/}"/model_*.pt 2>/dev/null | sed 's/.*model_\([0-9]*\)\.pt$/\1 &/' | sort -n | tail -1 | cut -d' ' -f2; }
# vmts ARGS...: the CLI of this tree, or of a frozen copy of the code when VMTS_SRC=path/to/src is set
# (so that editing the tree cannot touch a queued run).
vmts() {
  if [ -n "${VMTS_SRC:-}" ]; then
    .venv/bin/python -c "import sys; sys.path.insert(0, '$VMTS_SRC'); from vmts.cli import main; sys.exit(main())" "$@"
  else
    .venv/bin/vmts "$@"
  fi
}
# keep_newest DIR: delete every model_<N>.pt of DIR but the newest (what a stopped run commits).
keep_newest() {
  local keep ckpt
  keep=$(newest "$1")
  [ -n "$keep" ] || return 0
  for ckpt in "${1%/}"/model_*.pt; do [ "$(basename "$ckpt")" = "$(basename "$keep")" ] || rm "$ckpt"; done
}
# stop_matching PATTERN: SIGTERM every process whose command line matches PATTERN (a training saves a
# checkpoint and exits), and wait until each has exited.
stop_matching() {
  local pids pid
  pids=$(pgrep -f "$1" || true)
  for pid in $pids; do kill -TERM "$pid"; done
  for pid in $pids; do while kill -0 "$pid" 2> /dev/null; do sleep 2; done; done
}
# frozen_copy: the path of a detached worktree of HEAD under /tmp (made if missing), whose src/ a
# queued run imports, so that editing the tree cannot touch it.
frozen_copy() {
  local frozen
  frozen=/tmp/vmts_frozen_$(git rev-parse --short HEAD)
  [ -d "$frozen" ] || git worktree add --quiet --detach "$frozen" HEAD
  echo "$frozen"
}
# in_background SCRIPT LOG: run "SCRIPT --here" with nohup on a frozen copy of HEAD, appending to LOG.
in_background() {
  local frozen
  frozen=$(frozen_copy)
  mkdir -p "$(dirname "$2")"
  VMTS_SRC=$frozen/src nohup "$1" --here >> "$2" 2>&1 &
  echo "started: pid $! on $frozen; log $2"
}
