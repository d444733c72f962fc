"""The committed recipe student, exported and walked in plain MuJoCo: what a real D435i does to it must not fell it.

Two behaviours a robot relies on, each under both actuator models of ``vmts sim2sim``: on flat ground,
2 s in which the camera returns nothing at all (a covered or failed camera), and a stream in which
30% of every frame's pixels have no return (a D435i on dark or shiny ground).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vmts.cli import main

STUDENT_DIR = Path(__file__).resolve().parents[1] / "results" / "students" / "recipe" / "vmts_student"


def _newest_checkpoint() -> Path:
    found = sorted(STUDENT_DIR.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    assert found, f"no committed student checkpoint in {STUDENT_DIR}"
    return found[-1]


@pytest.fixture(scope="module")
def student_export(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("student_export")
    assert main(["export", "--checkpoint", str(_newest_checkpoint()), "--output", str(folder)]) == 0
    return folder


@pytest.mark.parametrize("actuator", ["servo", "pd_1khz"])
@pytest.mark.parametrize(
    "stream", [("--blank-depth-s", "2", "4"), ("--invalid-pixel-prob", "0.3")], ids=["blank_2s", "invalid_30pc"]
)
def test_the_student_keeps_walking_on_flat_ground(student_export, tmp_path, actuator, stream):
    args = ["sim2sim", "--policy", str(student_export), "--course", "flat", "--actuator", actuator]
    args += ["--depth", "raycast", "--no-video", "--duration-s", "6", "--output", str(tmp_path), *stream]
    assert main(args) == 0
    out = json.loads((tmp_path / f"flat_{actuator}.json").read_text())
    assert not out["fell"], f"fell at {out['time_s']} s ({out['fall_cause']})"
    assert out["distance_m"] > 1.0  # walking at the 0.4 m/s command, not standing
