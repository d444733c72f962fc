"""Terrain categories: the category t_p of each tile type, which the VMTS teacher's gate reads."""

from __future__ import annotations

import torch

from vmts.errors import ConfigError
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


def check_category_maps(maps: dict[str, tuple[int, ...]], names: dict[str, tuple[str, ...]]) -> None:
    """Every map gives one category per terrain type, each a valid index into its names.

    Raises:
        ConfigError: a map of another length than ``TERRAIN_TYPES`` (a type added on one side only),
            or a category index without a name.
    """
    for key, cats in maps.items():
        if len(cats) != len(TERRAIN_TYPES):
            raise ConfigError(
                f"CATEGORY_MAPS[{key!r}] has {len(cats)} entries for the {len(TERRAIN_TYPES)} terrain types "
                f"{list(TERRAIN_TYPES)}: give every type a category"
            )
        if key not in names or not all(0 <= c < len(names[key]) for c in cats):
            raise ConfigError(f"CATEGORY_MAPS[{key!r}] = {cats} has a category without a name in CATEGORY_NAMES")


check_category_maps(CATEGORY_MAPS, CATEGORY_NAMES)  # at import: a new terrain type must be given a category


def terrain_category(type_index: torch.Tensor, categories: str) -> torch.Tensor:
    """[N, C] one-hot terrain category of [N] tile type indices under the map ``categories``."""
    table = torch.tensor(CATEGORY_MAPS[categories], device=type_index.device)
    return torch.nn.functional.one_hot(table[type_index], len(CATEGORY_NAMES[categories])).float()
