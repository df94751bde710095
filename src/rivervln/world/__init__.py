"""Procedural river worlds: a branching water network, 16 object categories, and fast queries.

Entry points: :func:`sample_world`, :func:`load_world`, :func:`save_world`, :class:`World`.
"""

from rivervln.world.branch import BlockRecord, Branch
from rivervln.world.categories import CATEGORIES, COLORS, FAMILIES
from rivervln.world.generator import WorldOptions, sample_world
from rivervln.world.io import load_world, save_world, world_from_dict
from rivervln.world.model import SCHEMA_VERSION, World
from rivervln.world.objects import WorldObject
from rivervln.world.queries import OccupancyGrid, WaterMap

__all__ = [
    "BlockRecord", "Branch", "CATEGORIES", "COLORS", "FAMILIES", "OccupancyGrid", "SCHEMA_VERSION",
    "WaterMap", "World", "WorldObject", "WorldOptions", "load_world", "sample_world", "save_world",
    "world_from_dict",
]
