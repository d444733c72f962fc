"""Quick-start training speed of several commits of this repository, one after another, in one run.

Run:  python benchmarks/commit_rate.py COMMIT [COMMIT ...] [--iters 10] [--rounds 1] [--out F.json]
          [--train-args "--preset cpu_terrain --method vmts_teacher"]

For each commit it checks the tree out into a temporary git worktree and runs that commit's own
``vmts train`` (the quick start: its default preset, 1024 robots on flat ground; ``--train-args``
adds options, e.g. another preset and method of 1024 robots x 24 steps an iteration) for
``--iters`` iterations in a scratch log folder, with the commit's ``src`` first on ``PYTHONPATH``
and this environment's packages. It parses the progress lines and reports the mean collection
time, update time and samples/s of the iterations after the first two (warm-up). With
``--rounds R`` every commit runs R times, interleaved in the order A B, B A, A B, ... so that a drift of
the machine's speed favours none of them; the table gives the range over the rounds. This is how a slowdown
is bisected: the same command on every commit, nothing else running.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from vmts.measurements import default_out, write_results

REPO = Path(__file__).resolve().parents[1]
LINE = re.compile(r"collect ([0-9.]+)s, learn ([0-9.]+)s")


def run_commit(commit: str, iters: int, scratch: Path, extra: list[str]) -> dict:
    """Train ``iters`` iterations with ``commit``'s code; mean seconds and samples/s after 2 warm-up iterations."""
    tree = scratch / f"tree_{commit}"
    if not tree.exists():
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-f", str(tree), commit], check=True)
    code = "import sys; from vmts.cli import main; sys.exit(main(sys.argv[1:]))"
    args = ["train", *extra, "--max-iterations", str(iters), "--log-root", str(scratch / f"logs_{commit}")]
    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=tree, env=env, capture_output=True, text=True)
    rows = [tuple(map(float, m.groups())) for m in map(LINE.search, out.stdout.splitlines()) if m][2:]
    if not rows:
        raise SystemExit(f"{commit}: no progress lines (exit {out.returncode}):\n{out.stderr[-2000:]}")
    collect = sum(r[0] for r in rows) / len(rows)
    update = sum(r[1] for r in rows) / len(rows)
    samples = 1024 * 24  # the quick start's robots x steps per iteration, on every commit measured here
    return {
        "collect_s": round(collect, 3),
        "update_s": round(update, 3),
        "samples_per_s": round(samples / (collect + update)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("commits", nargs="+")
    ap.add_argument("--iters", type=int, default=10)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--train-args", default="", help="more options of vmts train, one string")
    ap.add_argument("--out", default=default_out(__file__))
    args = ap.parse_args()
    if args.iters < 3:
        ap.error(f"--iters must be >= 3 (the first two are warm-up), got {args.iters}")
    subjects = {
        c: subprocess.run(
            ["git", "-C", str(REPO), "log", "-1", "--format=%h %ad %s", "--date=format:%m-%d %H:%M", c],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        for c in args.commits
    }
    results: dict[str, list[dict]] = {c: [] for c in args.commits}
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp)
        try:
            for k in range(args.rounds):
                for c in args.commits if k % 2 == 0 else args.commits[::-1]:  # ABBA: a drift favours none
                    r = run_commit(c, args.iters, scratch, args.train_args.split())
                    results[c].append(r)
                    print(f"{subjects[c][:90]:90s} | {r['samples_per_s']:6d} samples/s", flush=True)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "prune"], check=False)
    table = []
    for c in args.commits:
        sps = [r["samples_per_s"] for r in results[c]]
        table.append({"commit": subjects[c], "samples_per_s_range": [min(sps), max(sps)], "rounds": results[c]})
    print("\n| commit | samples/s | collect (s) | update (s) |\n|---|---|---|---|")
    for row in table:
        lo, hi = row["samples_per_s_range"]
        col = [r["collect_s"] for r in row["rounds"]]
        upd = [r["update_s"] for r in row["rounds"]]
        print(f"| {row['commit'][:70]} | {lo}-{hi} | {min(col)}-{max(col)} | {min(upd)}-{max(upd)} |")
    if args.out:
        settings = {"iters": args.iters, "rounds": args.rounds, "train_args": args.train_args}
        write_results(args.out, settings, commits=table)


if __name__ == "__main__":
    main()
