"""Top-down world maps (matplotlib, Agg): water, banks, every object drawn and labelled, centerlines."""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.patches import Polygon as PolygonPatch  # noqa: E402

from rivervln.utils.atomic import atomic_write  # noqa: E402
from rivervln.world.footprints import footprint, obstacle_parts  # noqa: E402
from rivervln.world.model import World  # noqa: E402

PALETTE = {
    "red": "#d62728", "green": "#2ca02c", "yellow": "#f2c80f", "blue": "#1f5fbf", "white": "#f4f4f4",
    "orange": "#ff7f0e", "black": "#222222",
}
CATEGORY_STYLE = {  # fallback face colour, marker label
    "bridge": ("#8c6d46", "bridge"), "bridge_opening": ("#000000", ""), "direction_sign": ("#ffffff", "sign"),
    "light_gate": ("#ffffff", "gate"), "buoy": ("#ff7f0e", "buoy"), "building": ("#9a8f86", "bldg"),
    "house": ("#c08a5a", "house"), "tower": ("#888888", "tower"), "lighthouse": ("#ffffff", "lighthouse"),
    "tree": ("#3b7d3b", ""), "dock": ("#7a5a3a", "dock"), "moored_boat": ("#dddddd", "boat"),
    "crane": ("#f2c80f", "crane"), "lamp_post": ("#555555", ""), "barrel": ("#1f5fbf", ""),
    "rock": ("#6b6b6b", "rock"),
}
LAND = "#d9cfae"
WATER = "#8fc1e3"


def _face(obj) -> str:
    color = obj.attributes.get("color")
    return PALETTE.get(color, CATEGORY_STYLE[obj.category][0])


def draw_world(world: World, ax=None, *, labels: bool = True, centerlines: bool = True):
    """Draw ``world`` top-down on a matplotlib axis (created if None); returns the axis."""
    if ax is None:
        _, ax = plt.subplots(figsize=(13, 9), dpi=110)
    xmin, ymin, xmax, ymax = world.bounds
    ax.set_facecolor(LAND)
    for poly in getattr(world.water, "geoms", [world.water]):
        ax.add_patch(PolygonPatch(np.asarray(poly.exterior.coords), closed=True, fc=WATER, ec="#4a7fa8", lw=1.2))
        for hole in poly.interiors:
            ax.add_patch(PolygonPatch(np.asarray(hole.coords), closed=True, fc=LAND, ec="#4a7fa8", lw=1.0))
    if centerlines:
        for b in world.branches:
            ax.plot(b.points[:, 0], b.points[:, 1], ls="--", lw=0.8, color="#2f5f8a", alpha=0.8)
            mid = b.points[len(b.points) // 2]
            ax.annotate(f"branch {b.id}" + (f" ({b.side})" if b.side else ""), mid, fontsize=7,
                        color="#1d3d5c", ha="center")
            end = b.points[-1]
            h = b.headings[-1]
            ax.annotate("", xy=end + 4 * np.array([math.cos(h), math.sin(h)]), xytext=end,
                        arrowprops={"arrowstyle": "->", "color": "#1d3d5c"})
    for obj in sorted(world.objects, key=lambda o: o.category == "bridge_opening"):
        _draw_object(ax, world, obj, labels)
    _legend(ax)
    sx, sy, syaw = world.start_pose
    ax.plot([sx], [sy], marker=(3, 0, math.degrees(syaw) - 90), ms=12, color="#e0218a")
    ax.annotate("start", (sx, sy), xytext=(4, 4), textcoords="offset points", fontsize=8, color="#e0218a")
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"RiverVLN world — seed {world.seed}, {world.family}, "
                 f"{world.channel_length:.0f} m of channel, {len(world.objects)} objects")
    return ax


def _legend(ax) -> None:
    handles = [
        Patch(fc=WATER, ec="#4a7fa8", label="water"),
        Line2D([], [], ls="--", color="#2f5f8a", label="branch centerline (downstream →)"),
        Line2D([], [], color="#ffd34d", lw=2.2, label="bridge opening (L/M/R)"),
        Patch(fc="#4a3a28", label="pier"),
        Line2D([], [], ls=":", color="#777777", marker="o", ms=3, label="light gate (posts)"),
        Line2D([], [], ls="", marker="s", mfc="white", mec="k", label="direction sign"),
        Line2D([], [], ls="", marker="^", color="#e0218a", label="vessel start"),
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, framealpha=0.9)


def _draw_object(ax, world: World, obj, labels: bool) -> None:
    c = obj.category
    if c == "bridge_opening":
        p = np.asarray(obj.pose)
        n = np.array([-math.sin(p[2]), math.cos(p[2])]) * obj.size[1] / 2
        ax.plot([p[0] - n[0], p[0] + n[0]], [p[1] - n[1], p[1] + n[1]], color="#ffd34d", lw=2.2, alpha=0.9)
        if labels:
            ax.annotate(obj.attributes["side"][0].upper(), p[:2], fontsize=6, ha="center", va="center",
                        color="#5a3d00")
        return
    if c == "bridge":
        deck = footprint(obj)
        ax.add_patch(PolygonPatch(np.asarray(deck.exterior.coords), fc=_face(obj), ec="k", lw=0.6, alpha=0.45))
        for pier in obstacle_parts(obj):
            ax.add_patch(PolygonPatch(np.asarray(pier.exterior.coords), fc="#4a3a28", ec="k", lw=0.5))
    elif c == "light_gate":
        for post in obstacle_parts(obj):
            ax.add_patch(PolygonPatch(np.asarray(post.exterior.coords), fc=_face(obj), ec="k", lw=0.8))
        a, b = [np.asarray(p.centroid.coords[0]) for p in obstacle_parts(obj)]
        ax.plot([a[0], b[0]], [a[1], b[1]], ls=":", color=_face(obj), lw=1.5)
    elif c == "direction_sign":
        p = np.asarray(obj.pose)
        ax.plot([p[0]], [p[1]], marker="s", ms=6, mfc=_face(obj), mec="k")
        arrow = "←" if obj.attributes["direction"] == "left" else "→"
        if labels:
            ax.annotate(f"sign {arrow}", p[:2], xytext=(3, -9), textcoords="offset points", fontsize=7)
        return
    else:
        poly = footprint(obj)
        ax.add_patch(PolygonPatch(np.asarray(poly.exterior.coords), fc=_face(obj), ec="#333333", lw=0.5))
    label = CATEGORY_STYLE[c][1]
    if labels and label:
        color = obj.attributes.get("color")
        text = f"{color} {label}" if color and c != "barrel" else label
        if c == "bridge":
            text += f" ({obj.attributes['count']})"
        ax.annotate(text, obj.pose[:2], xytext=(3, 3), textcoords="offset points", fontsize=6.5,
                    color="#202020")


def save_world_png(world: World, path: str | os.PathLike) -> Path:
    """Render the top-down map of ``world`` to a PNG at ``path``."""
    path = Path(path)
    fig, ax = plt.subplots(figsize=(13, 9), dpi=110)
    draw_world(world, ax)
    fig.tight_layout()
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))
    finally:
        plt.close(fig)


__all__ = ["draw_world", "save_world_png"]
