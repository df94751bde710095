"""The RiverVLN dataset: episode building, the parallel resumable builder, loading, statistics, pictures."""

from rivervln.data.builder import SCALES, build_dataset, plan_routes
from rivervln.data.episode import RouteSpec, build_route
from rivervln.data.format import FORMAT_VERSION, DatasetFormatError
from rivervln.data.loader import Episode, RiverVLNDataset, future_increments

__all__ = ["FORMAT_VERSION", "SCALES", "DatasetFormatError", "Episode", "RiverVLNDataset", "RouteSpec",
           "build_dataset", "build_route", "future_increments", "plan_routes"]
