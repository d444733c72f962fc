"""Every script of benchmarks/ and analysis/ imports against today's package (its main is not run)."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted([*(ROOT / "benchmarks").rglob("*.py"), *(ROOT / "analysis").glob("*.py")])


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_script_imports(script: Path, monkeypatch):
    monkeypatch.syspath_prepend(str(script.parent))  # as `python benchmarks/x.py` runs: its folder on the path
    spec = importlib.util.spec_from_file_location(f"_script_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    assert callable(getattr(module, "main", None)) or script.stem == "training_rate", f"{script} has no main()"


def test_results_have_one_layout(tmp_path):
    """The one writer: settings, the machine (host, CPU, cores, versions) and the figures."""
    import json

    from vmts.measurements import default_out, write_results

    assert default_out("benchmarks/step_cost.py") == "logs/benchmarks/step_cost.json"
    write_results(tmp_path / "r.json", {"envs": 4}, figure=1.5)
    out = json.loads((tmp_path / "r.json").read_text())
    assert list(out) == ["settings", "machine", "figure"] and out["settings"] == {"envs": 4}
    assert {"host", "cpu", "cores", "python", "torch", "mujoco"} <= set(out["machine"])
