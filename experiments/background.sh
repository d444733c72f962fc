#!/usr/bin/env bash
# Run a command in the background, its output in logs/experiments/NAME.log and its pid in
# logs/experiments/NAME.pid (experiments/stop.sh NAME ends it: a training saves a checkpoint first).
#   experiments/background.sh NAME COMMAND [ARGS...]
set -eu
cd "$(dirname "$0")/.."
name=${1:?usage: experiments/background.sh NAME COMMAND [ARGS...]}
shift
mkdir -p logs/experiments
pidfile=logs/experiments/$name.pid
if [ -f "$pidfile" ] && kill -0 "$(cat "$pidfile")" 2> /dev/null; then
  echo "$name is running (pid $(cat "$pidfile")); experiments/stop.sh $name ends it" >&2
  exit 1
fi
nohup "$@" >> "logs/experiments/$name.log" 2>&1 &
echo $! > "$pidfile"
echo "started $name: pid $!, log logs/experiments/$name.log"
