"""A markdown table of ``vmts eval --protocol paper`` results, per terrain type, side by side.

Run:  python analysis/protocol_table.py --evals NAME=EVAL.json [NAME=EVAL.json ...] [--reference NAME] [--out TABLE.md]

Each cell is the mean over the eval's seeds +- the 95% half-width over seeds (``policy_ci95``) of the
survival time (s, of the protocol's 100 s) and of the linear-velocity error (m/s); the first row is all
terrain types together, then one row per type, and the last row the base-height error (m).

The protocol gives each terrain type the robots of the policy's own training proportions, so two
policies trained on different mixes are not compared on the same worlds by their "all" row. Where
the mixes differ, each row names every eval's robots, and one more row gives every policy's
survival weighted to the first eval's robots per type (``survival_on_mix``): the figure for a
teacher and its student, the student first. ``vmts eval --robots-from STUDENT_CKPT`` measures the
teacher on the student's worlds directly instead.

``--reference NAME`` adds a row of every eval's survival as a share of NAME's: where the two ran the
same seeds on the same robots per type (the same worlds, commands and spawn states), the mean of
the seed-by-seed ratios +- its 95% half-width (``paired_share``); otherwise the ratio of the means.

Example:  python analysis/protocol_table.py --evals STUDENT=s.json TEACHER=t.json --reference TEACHER
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from vmts.evaluation.protocol import paired_share, robots_per_type


def _cell(mean: dict, ci: dict) -> str:
    s, v = mean["survival_time_s"], mean["lin_vel_error_m_s"]
    return f"{s:.1f} +- {ci.get('survival_time_s', 0.0):.1f} s / {v:.3f} +- {ci.get('lin_vel_error_m_s', 0.0):.3f}"


def survival_on_mix(per_type: dict[str, dict], counts: dict[str, int]) -> float:
    """Survival (s) of a policy's per-type results weighted by ``counts`` (type -> robots).

    ``per_type`` is an eval's ``policy.per_terrain_type``; every type of ``counts`` must be in it.
    """
    missing = sorted(set(counts) - set(per_type))
    if missing:
        raise ValueError(f"the eval has no robots on {missing}; it has {sorted(per_type)}")
    total = sum(counts.values())
    if total <= 0:
        raise ValueError(f"robot counts must sum to a positive number, got {counts!r}")
    return sum(per_type[t]["survival_time_s"] * n for t, n in counts.items()) / total


def table(evals: dict[str, dict], reference: str | None = None) -> str:
    """The markdown table of ``evals`` (name -> a paper-protocol eval JSON), with the share of
    ``reference``'s survival if named."""
    names = list(evals)
    first = evals[names[0]]["policy"]["per_terrain_type"]
    robots = [robots_per_type(e) for e in evals.values()]
    same_mix = all(r == robots[0] for r in robots)
    lines = [
        "| terrain | " + " | ".join(f"{n}: survival / vel. error" for n in names) + " |",
        "|---|" + "---|" * len(names),
    ]
    lines.append("| all | " + " | ".join(_cell(e["policy"], e.get("policy_ci95", {})) for e in evals.values()) + " |")
    for t in first:
        cells = []
        for e in evals.values():
            m = e["policy"]["per_terrain_type"].get(t)
            ci = e.get("policy_ci95", {}).get("per_terrain_type", {}).get(t, {})
            cells.append(_cell(m, ci) if m else "-")
        counts = first[t]["num_robots"] if same_mix else " / ".join(str(r.get(t, 0)) for r in robots)
        lines.append(f"| {t} ({counts} robots) | " + " | ".join(cells) + " |")
    heights = [
        f"{e['policy']['base_height_error_m']:.4f} +- {e.get('policy_ci95', {}).get('base_height_error_m', 0.0):.4f} m"
        for e in evals.values()
    ]
    lines.append("| base height error | " + " | ".join(heights) + " |")
    if not same_mix:
        weighted = [f"{survival_on_mix(e['policy']['per_terrain_type'], robots[0]):.1f} s" for e in evals.values()]
        lines.append(f"| all, survival on {names[0]}'s robots per type | " + " | ".join(weighted) + " |")
    if reference is not None:
        if reference not in evals:
            raise ValueError(f"--reference {reference!r} is not one of the evals {names}")
        cells = []
        for e in evals.values():
            share, half, paired = paired_share(e, evals[reference])
            cells.append(f"{100 * share:.1f}" + (f" +- {100 * half:.1f}%" if half is not None else "%"))
            cells[-1] += " (paired by seed)" if paired else " (ratio of means)"
        lines.append(f"| all, survival as a share of the survival of {reference} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--evals", nargs="+", required=True, help="NAME=path/to/eval.json")
    ap.add_argument("--reference", default=None, help="NAME of the eval that the share-of-survival row divides by")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    evals = {}
    for item in args.evals:
        name, sep, path = item.partition("=")
        if not sep or not name or not Path(path).is_file():
            raise SystemExit(f"--evals entries must be NAME=EXISTING_FILE.json, got {item!r}")
        data = json.loads(Path(path).read_text())
        if data.get("protocol") != "paper":
            raise SystemExit(f"{path} is a {data.get('protocol')!r}-protocol eval; expected --protocol paper")
        evals[name] = data
    seeds = {n: e.get("seeds") for n, e in evals.items()}
    try:
        body = table(evals, args.reference)
    except ValueError as e:  # an unknown --reference, or a mix the weighting cannot take: one line, no traceback
        raise SystemExit(str(e)) from None
    out = body + f"\nSeeds: {seeds}; mean over seeds +- 95% half-width.\n"
    print(out)
    if args.out:
        args.out.write_text(out)
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
