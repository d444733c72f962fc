"""``vmts reproduce``: the paper's comparison as one resumable command (plan, stages, report)."""

from vmts.reproduce.plan import PAPER_TABLE, REPRODUCE_PRESETS, TABLE_METHODS
from vmts.reproduce.run import ReproduceCfg, reproduce, run_reproduce_cli

__all__ = ["PAPER_TABLE", "REPRODUCE_PRESETS", "TABLE_METHODS", "ReproduceCfg", "reproduce", "run_reproduce_cli"]
