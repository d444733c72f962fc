#!/usr/bin/env bash
# Run here before a visit to the GPU machine: fetch the wheels it lacks (benchmarks/gpu/wheels.txt, for its
# Python 3.12), pack them into parts that each fit in one call beside this checkout, and print the calls.
#
#   bash benchmarks/gpu/prepare.sh        # -> .gpu/wheels/, .gpu/call_<k>/ (ignored by git)
set -euo pipefail
cd "$(dirname "$0")/../.."
PY=${PYTHON:-.venv/bin/python}
MIN_PART_MIB=${MIN_PART_MIB:-8}
mkdir -p .gpu/wheels
"$PY" -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64 \
  --platform manylinux2014_x86_64 -d .gpu/wheels -r benchmarks/gpu/wheels.txt
# keep only the listed versions (an older download beside them would be packed too)
"$PY" - <<'PY'
import re
from pathlib import Path
want = {re.sub(r"[-_.]+", "_", l.split("==")[0]).lower() + "-" + l.split("==")[1].strip()
        for l in Path("benchmarks/gpu/wheels.txt").read_text().splitlines() if l and not l.startswith("#")}
for w in Path(".gpu/wheels").glob("*.whl"):
    name, version = w.name.split("-")[:2]
    if f"{re.sub(r'[-_.]+', '_', name).lower()}-{version}" not in want:
        print(f"removing {w.name}: not in wheels.txt"); w.unlink()
PY
part=$("$PY" benchmarks/gpu/bundle.py tree)
if ! "$PY" -c "import sys; sys.exit(0 if float('$part') >= $MIN_PART_MIB else 1)"; then
  echo "prepare.sh: only $part MiB of a call's 64 MiB are left beside this checkout (at least $MIN_PART_MIB needed)." >&2
  echo "Make the checkout smaller (vmts slim; fewer committed checkpoints) and run it again." >&2
  exit 1
fi
"$PY" benchmarks/gpu/bundle.py pack --wheels .gpu/wheels --out .gpu --part-mib "$part"
echo
echo "Wheels (MiB):"; du -m .gpu/wheels/*.whl | sort -n | sed 's|.gpu/wheels/|  |'
echo "Parts, each with the checkout ($(du -ch .gpu/call_*/part_* | tail -1 | cut -f1) in all):"
du -b .gpu/call_*/part_* | awk '{printf "  %s %.1f MiB\n", $2, $1 / 1048576}'
n=$(ls -d .gpu/call_* | wc -l)
echo
echo "On the GPU machine, make these $n calls back to back (a warm machine is given back 30 s after a call):"
for k in $(seq 1 "$n"); do
  t=60; [[ $k -eq $n ]] && t=540
  echo "  run  carry=[\".gpu/call_$k\"]  timeout_s=$t  command=\"bash benchmarks/gpu/run.sh\""
done
echo "The last call unpacks the wheels and runs the check (under 8 min); commit what it writes to \$OUT under results/gpu/."
