"""``vmts sim-robot`` + ``vmts deploy`` over LimX's SDK on loopback, with the committed VMTS student.

Two processes per test, each with its own ``MROS_DOMAIN_ID`` so that parallel runs stay apart. The
simulated D435i is 128 x 80 pixels at 87 deg: the student's own field of view (61 deg vertically),
which a real D435i (58 deg) does not cover (``docs/deploy.md``).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("limxsdk")
pytestmark = pytest.mark.slow  # real-time processes: about 30 s each

STUDENT = "results/students/vmts_student/model_600.pt"
VMTS = [sys.executable, "-m", "vmts.cli"]


@pytest.fixture(scope="module")
def student_export(tmp_path_factory):
    out = tmp_path_factory.mktemp("student_export")
    subprocess.run([*VMTS, "export", "--checkpoint", STUDENT, "--output", str(out)], check=True, capture_output=True)
    return out


def _env(domain: int) -> dict:
    return os.environ | {"ROBOT_TYPE": "PF_P441C", "MROS_DOMAIN_ID": str(domain), "OMP_NUM_THREADS": "1"}


def _pair(policy: Path, tmp: Path, domain: int, sim_s: float, deploy_s: float):
    sim = subprocess.Popen(
        [*VMTS, "sim-robot", "--course", "flat", "--policy", str(policy), "--camera-size", "128", "80"]
        + ["--duration-s", str(sim_s), "--output", str(tmp / "sim.json")],
        env=_env(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    time.sleep(3.0)  # the simulator side is up
    dep = subprocess.Popen(
        [*VMTS, "deploy", "--policy", str(policy), "--command-source", "fixed", "--command", "0.4", "0", "0"]
        + ["--depth-source", "sim", "--duration-s", str(deploy_s), "--log", str(tmp / "deploy.jsonl")]
        # 0.2 s, not the robot's 40 ms: a test machine busy with other work still passes the pipeline's check
        + ["--safety.max-state-age-s", "0.2"],
        env=_env(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    return sim, dep


def _records(tmp: Path) -> list[dict]:
    return [json.loads(line) for line in (tmp / "deploy.jsonl").read_text().splitlines()]


def _skip_without_transport(tmp: Path, sim_summary: dict | None) -> None:
    """Skip where the SDK's UDP multicast cannot run on this machine's loopback (nothing crossed either way)."""
    modes = [r.get("mode") for r in _records(tmp) if "mode" in r]
    if "stand" not in modes and (sim_summary is None or sim_summary["first_command_s"] is None):
        pytest.skip("LimX's SDK exchanged nothing over loopback on this machine (UDP multicast unavailable)")


def test_the_student_stands_up_and_walks_2_m_at_0_4_m_s(student_export, tmp_path):
    sim, dep = _pair(student_export, tmp_path, 40 + os.getpid() % 100, 14.0, 10.0)
    dep_out = dep.communicate(timeout=60)[0]
    sim_out = sim.communicate(timeout=60)[0]
    assert dep.returncode == 0, dep_out[-2000:]
    summary = json.loads((tmp_path / "sim.json").read_text())
    _skip_without_transport(tmp_path, summary)
    modes = [r.get("mode") for r in _records(tmp_path) if "mode" in r]
    assert modes == ["wait", "stand", "walk", "damp"], dep_out[-2000:]
    assert summary["distance_m"] >= 2.0, sim_out[-2000:]
    assert summary["realtime_factor"] > 0.8


def test_the_simulator_stopping_sends_the_controller_to_damping(student_export, tmp_path):
    sim, dep = _pair(student_export, tmp_path, 140 + os.getpid() % 100, 30.0, 20.0)
    time.sleep(4.0)  # standing done, walking
    sim.send_signal(signal.SIGKILL)
    sim.communicate(timeout=30)
    dep_out = dep.communicate(timeout=60)[0]
    _skip_without_transport(tmp_path, None)
    damp = [r for r in _records(tmp_path) if r.get("mode") == "damp"]
    # State and IMU both stop with the simulator; the watchdog names whichever it finds stale first.
    assert damp and damp[0]["reason"].startswith(("stale state", "stale imu")), dep_out[-2000:]
    assert dep.returncode == 0
