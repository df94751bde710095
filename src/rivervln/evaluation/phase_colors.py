"""One colour per phase for every picture of a closed-loop episode (the maps of
:mod:`~rivervln.evaluation.episode_media` and the report's phase timelines), without matplotlib."""

from __future__ import annotations

from rivervln.tasks.plan import PHASES

PHASE_COLORS = dict(zip(PHASES, ["#7f7f7f", "#1f77b4", "#2ca02c", "#ff7f0e", "#d62728", "#9467bd", "#8c564b"],
                        strict=True))
