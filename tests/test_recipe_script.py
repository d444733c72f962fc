"""experiments/recipe.sh's sittings, driven with a stand-in `vmts` that records how it was called."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RECIPE = ROOT / "experiments" / "recipe.sh"


def sitting(tmp_path: Path, checkpoints: list[int], **env: str) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run recipe.sh on a results folder holding ``model_N.pt`` for each N; returns the run and the calls."""
    out = tmp_path / "out"
    out.mkdir()
    for n in checkpoints:
        (out / f"model_{n}.pt").write_bytes(b"")
    calls = tmp_path / "calls.txt"
    fake = tmp_path / "vmts"
    fake.write_text(f'#!/usr/bin/env bash\necho "$*" >> {calls}\n')
    fake.chmod(0o755)
    run = subprocess.run(
        ["bash", str(RECIPE)],
        env={**os.environ, "VMTS": str(fake), "OUT": str(out), "METHOD": "vmts_student", "TEACHER": "t.pt", **env},
        capture_output=True,
        text=True,
        timeout=60,
    )
    return run, calls.read_text().splitlines() if calls.is_file() else []


def test_iterations_resume_to_the_target(tmp_path):
    run, calls = sitting(tmp_path, [400, 935], ITERATIONS="1178")
    out = tmp_path / "out"
    assert run.returncode == 0, run.stderr
    assert calls == [
        f"train --resume {out}/model_935.pt --max-iterations 1178 --max-minutes 0",
        f"plot --run {out}",
        f"eval --checkpoint {out}/model_935.pt --protocol paper --output {out}/eval_paper.json",
    ]


def test_iterations_reached_only_evaluates(tmp_path):
    run, calls = sitting(tmp_path, [1178], ITERATIONS="1178")
    assert run.returncode == 0, run.stderr
    assert [c.split()[0] for c in calls] == ["plot", "eval"]


@pytest.mark.parametrize("bad", ["12k", "0", "-5", "0100"])
def test_iterations_must_be_a_positive_whole_number(tmp_path, bad):
    run, calls = sitting(tmp_path, [10], ITERATIONS=bad)
    assert run.returncode == 2 and calls == []
    assert f"ITERATIONS must be a positive whole number, got '{bad}'" in run.stderr


def test_eval_0_trains_and_plots_only(tmp_path):
    run, calls = sitting(tmp_path, [1178], ITERATIONS="1178", EVAL="0")
    assert run.returncode == 0, run.stderr
    assert [c.split()[0] for c in calls] == ["plot"]
