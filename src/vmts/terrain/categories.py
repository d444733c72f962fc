"""Terrain categories: the category t_p of each tile type, which the VMTS teacher's gate reads."""

from __future__ import annotations

import torch

from vmts.errors import ConfigError
from vmts.terrain.tile_types import PAPER_CATEGORIES, TERRAIN_TYPES, TileTypesCfg

CATEGORY_NAMES: dict[str, tuple[str, ...]] = {
    "types": TERRAIN_TYPES,
    "paper": PAPER_CATEGORIES,
}
"""Names of the categories of each map, in category order."""


def _paper_map() -> tuple[int, ...]:
    """Each type's ``paper_category`` as its index in ``PAPER_CATEGORIES``."""
    cats = {t: TileTypesCfg().of(t).paper_category for t in TERRAIN_TYPES}
    unknown = {t: c for t, c in cats.items() if c not in PAPER_CATEGORIES}
    if unknown:
        raise ConfigError(f"tile types {unknown} name a paper_category that is not one of {list(PAPER_CATEGORIES)}")
    return tuple(PAPER_CATEGORIES.index(c) for c in cats.values())


CATEGORY_MAPS: dict[str, tuple[int, ...]] = {
    "types": tuple(range(len(TERRAIN_TYPES))),
    "paper": _paper_map(),
}
"""Terrain category of each tile type (``TERRAIN_TYPES`` order), per ``env.terrain_categories``.

"types": one category per type (7). "paper": the paper's 4 categories plane / slope / rough /
stairs, each type's ``paper_category`` (``vmts.terrain.tile_types``): slopes up and down are
"slope", stairs up and down are "stairs", and the discrete obstacles are read as "stairs" too: like
stairs they are box edges that the feet must clear (rough ground is a continuous surface). Flat
ground (``terrain.kind = "flat"``) is category 0, "plane".
"""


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
