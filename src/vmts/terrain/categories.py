"""Terrain categories: the category t_p of each tile type, which the VMTS teacher's gate reads."""

from __future__ import annotations

import torch

from vmts.terrain.config import TERRAIN_TYPES

CATEGORY_MAPS: dict[str, tuple[int, ...]] = {
    "types": (0, 1, 2, 3, 4, 5, 6),
    "paper": (0, 1, 1, 2, 3, 3, 3),
}
"""Terrain category of each tile type (``TERRAIN_TYPES`` order), per ``env.terrain_categories``.

"types": one category per type (7). "paper": the paper's 4 categories plane / slope / rough /
stairs; slopes up and down are "slope", stairs up and down are "stairs", and the discrete obstacles
are read as "stairs" too: like stairs they are box edges that the feet must clear (rough ground is
a continuous surface). Flat ground (``terrain.kind = "flat"``) is category 0, "plane".
"""

CATEGORY_NAMES: dict[str, tuple[str, ...]] = {
    "types": TERRAIN_TYPES,
    "paper": ("plane", "slope", "rough", "stairs"),
}
"""Names of the categories of each map, in category order."""


def terrain_category(type_index: torch.Tensor, categories: str) -> torch.Tensor:
    """[N, C] one-hot terrain category of [N] tile type indices under the map ``categories``."""
    table = torch.tensor(CATEGORY_MAPS[categories], device=type_index.device)
    return torch.nn.functional.one_hot(table[type_index], len(CATEGORY_NAMES[categories])).float()
