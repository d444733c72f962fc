"""The GPU kit (benchmarks/gpu/): its wheel bundle, its pins, and a rehearsal of its run on Warp's CPU device."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks" / "gpu"))
import bundle  # noqa: E402


def _wheel(path: Path, files: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name, data in files.items():
            z.writestr(name, data)
    return path


def test_the_bundle_travels_in_parts_and_unpacks_to_a_site(tmp_path):
    wheels = tmp_path / "wheels"
    wheels.mkdir()
    payload = os.urandom(300_000)  # incompressible: the parts are really cut
    _wheel(
        wheels / "warp_lang-1.0-py3-none-any.whl",
        {
            "warp/__init__.py": b"x = 1\n",
            "warp/bin/warp.so": payload,
            "warp/bin/warp-clang.so": b"cpu compiler",
            "warp/examples/a.usd": b"asset",
        },
    )
    _wheel(
        wheels / "pkg-2.0-py3-none-any.whl",
        {
            "pkg/__init__.py": b"y = 2\n",
            "pkg-2.0.data/purelib/extra.py": b"z = 3\n",
            "pkg-2.0.data/scripts/tool": b"#!/bin/sh\n",
        },
    )
    manifest = bundle.pack(wheels, tmp_path / "out", part_mib=0.1)
    calls = sorted((tmp_path / "out").glob("call_*"))
    assert len(calls) == len(manifest["parts"]) == 3  # 300 kB in parts of 0.1 MiB
    assert all(p["bytes"] <= 0.1 * 2**20 for p in manifest["parts"])
    parts = tmp_path / "machine" / "parts"
    parts.mkdir(parents=True)
    for c in calls[:2]:
        for f in c.iterdir():
            (parts / f.name).write_bytes(f.read_bytes())
    with pytest.raises(SystemExit, match=r"parts \['part_3'\] have not arrived"):
        bundle.unpack(parts, tmp_path / "site")
    (parts / "part_3").write_bytes(b"damaged")
    with pytest.raises(SystemExit, match="part_3 is damaged"):
        bundle.unpack(parts, tmp_path / "site")
    (parts / "part_3").write_bytes((calls[2] / "part_3").read_bytes())
    bundle.unpack(parts, tmp_path / "site")
    site = tmp_path / "site"
    assert (site / "warp/bin/warp.so").read_bytes() == payload and (site / "extra.py").read_text() == "z = 3\n"
    assert not (site / "warp/bin/warp-clang.so").exists() and not (site / "warp/examples").exists()
    assert not (site / "tool").exists()
    with pytest.raises(SystemExit, match="expected a size > 0"):
        bundle.pack(wheels, tmp_path / "out", part_mib=0)
    _wheel(wheels / "other-1.0-py3-none-any.whl", {"pkg/__init__.py": b"y = 3\n"})
    with pytest.raises(SystemExit, match="pkg/__init__.py differs between"):
        bundle.pack(wheels, tmp_path / "out", part_mib=0.1)


def test_the_kits_pins_are_the_projects():
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    ours = dict(d.split("==") for d in deps)
    kit = dict(
        line.split("==")
        for line in (ROOT / "benchmarks/gpu/wheels.txt").read_text().splitlines()
        if line and not line.startswith("#")
    )
    shared = set(kit) & set(ours)
    assert {"mujoco", "mujoco-warp", "warp-lang", "rsl-rl-lib", "tensordict", "tyro"} <= shared
    assert {k: kit[k] for k in shared} == {k: ours[k] for k in shared}
    assert "torch" not in kit  # the GPU machine's own torch (2.11 + CUDA) is used


def test_the_kit_measures_what_the_checkout_carries():
    out = subprocess.run(
        [sys.executable, "benchmarks/gpu/bundle.py", "tree"], cwd=ROOT, capture_output=True, text=True, check=True
    )
    left = float(out.stdout.strip())
    carried = float(re.search(r"carries ([\d.]+) MiB", out.stderr).group(1))
    assert left == pytest.approx(64 - 1 - carried, abs=0.11)


@pytest.mark.slow
def test_the_rehearsal_runs_every_stage_on_warps_cpu_device(tmp_path):
    env = dict(os.environ, PYTHON=sys.executable, OUT=str(tmp_path / "out"), VMTS_GPU_STATE=str(tmp_path / "state"))
    proc = subprocess.run(
        ["bash", "benchmarks/gpu/run.sh", "--cpu-device"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    out = tmp_path / "out"
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert sorted(p.name for p in out.iterdir()) == [
        "cuda_tests.json",
        "gpu_bench.json",
        "log.txt",
        "train.json",
        "versions.json",
    ]
    tests = json.loads((out / "cuda_tests.json").read_text())
    assert tests["counts"] == {"passed": 3, "failed": 0, "error": 0, "skipped": 0}
    bench = json.loads((out / "gpu_bench.json").read_text())
    row = bench["rows"][0]
    assert row["robots"] == 8 and row["curriculum"]["graph_capture"] and row["depth_rays_per_s"] > 0
    train = json.loads((out / "train.json").read_text())
    assert train["iterations"] == 2 and train["method"] == "blind" and train["terrain"] == "flat"
    assert json.loads((out / "versions.json").read_text())["warp-lang"] == "1.19.0"
