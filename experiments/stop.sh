#!/usr/bin/env bash
# End a run started by experiments/background.sh NAME with SIGTERM (a training saves a checkpoint and
# exits; the next start goes on from it with --resume) and wait until the job has exited.
#   experiments/stop.sh NAME
set -eu
cd "$(dirname "$0")/.."
pidfile=logs/experiments/${1:?usage: experiments/stop.sh NAME}.pid
[ -f "$pidfile" ] || { echo "no $pidfile: $1 was not started by experiments/background.sh" >&2; exit 1; }
pid=$(cat "$pidfile")
if kill -0 "$pid" 2> /dev/null; then
  # a script (experiments/recipe.sh) waits on its command: signal that command, and the script goes on
  # to keep its outputs; a bare command is signalled itself
  pkill -TERM -P "$pid" || kill -TERM "$pid"
  while kill -0 "$pid" 2> /dev/null; do sleep 1; done
  echo "stopped $1 (pid $pid)"
else
  echo "$1 (pid $pid) is not running"
fi
rm -f "$pidfile"
