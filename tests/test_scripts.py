"""Every script of benchmarks/ and analysis/ imports against today's package (its main is not run)."""

import argparse
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPTS = sorted([*(ROOT / "benchmarks").rglob("*.py"), *(ROOT / "analysis").glob("*.py")])


def load_script(script: Path, monkeypatch) -> ModuleType:
    """Import a script as `python benchmarks/x.py` runs it: its folder on the path (its main is not run)."""
    monkeypatch.syspath_prepend(str(script.parent))
    spec = importlib.util.spec_from_file_location(f"_script_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_script_imports(script: Path, monkeypatch):
    module = load_script(script, monkeypatch)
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


def test_distillation_curves_average_a_window_of_minutes_or_of_iterations(monkeypatch):
    """(point - window, point]: by minutes of wall time, or by iterations for runs on machines of other speeds."""
    dc = load_script(ROOT / "analysis" / "distillation_curves.py", monkeypatch)
    m = {
        "iteration": [1.0, 2.0, 3.0, 4.0],
        "wall_s": [60.0, 120.0, 180.0, 240.0],
        "loss/behavior": [0.8, 0.6, 0.4, 0.2],
        "mean_episode_length_s": [2.0, 4.0, 6.0, 8.0],
    }
    w = dc.window_means(m, 3.0, 2.0)  # minutes 2 and 3
    assert w == pytest.approx({"behavior_loss": 0.5, "episode_length_s": 5.0, "iteration": 3.0, "minute": 3.0})
    w = dc.window_means(m, 4.0, 3.0, by_iteration=True)  # iterations 2, 3, 4
    assert w == pytest.approx({"behavior_loss": 0.4, "episode_length_s": 6.0, "iteration": 4.0, "minute": 4.0})
    assert dc.window_means(m, 9.0, 1.0) is None


def test_imitation_gap_splits_a_fallen_robots_steps_at_its_run_up(monkeypatch):
    """Robot 0 falls at step 3 (window 2: steps 2-3 are its run-up, 0-1 earlier); robot 1 never falls."""
    import torch

    ig = load_script(ROOT / "analysis" / "imitation_gap.py", monkeypatch)
    alive_at = torch.tensor([[1, 1], [1, 1], [1, 1], [1, 1], [0, 1]], dtype=torch.bool)
    near, far = ig.fall_windows(alive_at, torch.tensor([3, -1]), window=2)
    assert near[:, 0].tolist() == [False, False, True, True, False]
    assert far[:, 0].tolist() == [True, True, False, False, False]
    assert not near[:, 1].any() and not far[:, 1].any()


def test_imitation_gap_scores_a_decoded_height_map_by_hand(monkeypatch):
    """Robot 0: one point off by 1 of 4; robot 1: the right shape 3 too high (its shape error is 0)."""
    import torch

    ig = load_script(ROOT / "analysis" / "imitation_gap.py", monkeypatch)
    true = torch.tensor([[0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 0.0, 2.0]])
    decoded = torch.tensor([[0.0, 1.0, 0.0, 2.0], [3.0, 3.0, 3.0, 5.0]])
    e = ig.height_map_errors(decoded, true, torch.tensor([False, True, True, False]))
    # robot 0: errors (0, 1, 0, 0), their mean 0.25; true map's mean 0.5
    assert e[""].tolist() == pytest.approx([0.25, 9.0])
    assert e["shape_"].tolist() == pytest.approx([(3 * 0.0625 + 0.5625) / 4, 0.0])
    assert e["flat_"].tolist() == pytest.approx([(3 * 0.25 + 2.25) / 4] * 2)
    assert e["shape_under_"].tolist() == pytest.approx([(0.5625 + 0.0625) / 2, 0.0])
    assert e["flat_under_"].tolist() == pytest.approx([0.25, 0.25])


def test_imitation_gap_splits_time_gap_and_falls_by_the_commanded_direction(monkeypatch):
    """Robot 0 walks forward 2 steps, backward 2 and falls there; robot 1 stands (v_x 0.05) 4 steps. dt 0.5 s."""
    import torch

    ig = load_script(ROOT / "analysis" / "imitation_gap.py", monkeypatch)
    cmd_x = torch.tensor([[0.3, 0.05], [0.3, 0.05], [-0.3, 0.05], [-0.3, 0.05]])
    cls = ig.command_classes(cmd_x)
    assert cls.tolist() == [[0, 2], [0, 2], [1, 2], [1, 2]]
    alive_at = torch.ones(4, 2, dtype=torch.bool)
    steady = alive_at.clone()
    steady[3, 0] = False  # robot 0's run-up to its fall at step 3
    sq = torch.tensor([[0.1, 0.2], [0.3, 0.2], [0.5, 0.2], [0.9, 0.2]])
    out = ig.by_command(sq, cls, alive_at, steady, torch.tensor([3, -1]), dt=0.5)
    assert out["forward"] == pytest.approx(
        {"time_share": 0.25, "action_mse_outside_falls": 0.2, "falls": 0, "falls_per_robot_minute": 0.0}
    )
    # backward: 2 steps = 1 s = 1/60 min, one fall; its steady step is step 2 alone
    assert out["backward"] == pytest.approx(
        {"time_share": 0.25, "action_mse_outside_falls": 0.5, "falls": 1, "falls_per_robot_minute": 60.0}
    )
    assert out["other"]["time_share"] == 0.5 and out["other"]["falls"] == 0


def test_protocol_table_weights_survival_to_the_first_mix(monkeypatch):
    """A teacher's per-type survival, weighted to its student's robots: hand-computed."""
    table_script = load_script(ROOT / "analysis" / "protocol_table.py", monkeypatch)
    per_type = {"plane": {"survival_time_s": 90.0}, "stairs_up": {"survival_time_s": 60.0}}
    # 1 robot at 90 s and 3 at 60 s: (90 + 180) / 4
    assert table_script.survival_on_mix(per_type, {"plane": 1, "stairs_up": 3}) == pytest.approx(67.5)
    with pytest.raises(ValueError, match="rough"):
        table_script.survival_on_mix(per_type, {"rough": 2})


def test_shadow_gap_bins_the_steps_by_the_distance_to_the_first_obstacle(monkeypatch):
    import numpy as np

    sg = load_script(ROOT / "analysis" / "shadow_gap.py", monkeypatch)
    # the obstacle starts at 2.0 m: steps at 0.5 (-1.5), 1.2 and 1.3 (-0.8, -0.7), 1.9 (-0.1), 2.1 (+0.1), 5.0 (none)
    gaps = np.array([[0.5, 0.01], [1.2, 0.02], [1.3, 0.04], [1.9, 0.5], [2.1, 1.0], [5.0, 9.0]])
    bins = sg.binned_gap(gaps, 2.0)
    assert [b["steps"] for b in bins] == [1, 2, 0, 1, 1]
    assert [b["gap"] for b in bins] == pytest.approx([0.01, 0.03, None, 0.5, 1.0])
    along = sg.binned_gap(gaps, 2.0, sg.parse_bins("0:0.5,0.5:3.5"))  # on the obstacle and past it
    assert [(b["from_m"], b["to_m"], b["steps"]) for b in along] == [(0.0, 0.5, 1), (0.5, 3.5, 1)]
    assert [b["gap"] for b in along] == pytest.approx([1.0, 9.0])
    for bad in ("0:0.5,1", "1:0", "a:b"):
        with pytest.raises(argparse.ArgumentTypeError, match="a bin"):
            sg.parse_bins(bad)
