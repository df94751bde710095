"""``rivervln dataset show``: a route's map with the trajectory coloured by phase, and a strip of frames."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image, ImageDraw  # noqa: E402

from rivervln.data.loader import Episode  # noqa: E402
from rivervln.tasks.plan import PHASES  # noqa: E402
from rivervln.utils.atomic import atomic_write  # noqa: E402
from rivervln.world.plot import draw_world  # noqa: E402

PHASE_COLORS = dict(zip(PHASES, ("#9e9e9e", "#1f77b4", "#9467bd", "#2ca02c", "#d62728", "#ff7f0e", "#e377c2"),
                        strict=True))


def _frame_with_target(ep: Episode, k: int) -> np.ndarray:
    img = Image.fromarray(ep.image(k))
    draw = ImageDraw.Draw(img)
    for b in ep.boxes(k):
        if b.get("active"):
            draw.rectangle(tuple(b["box"]), outline=(255, 235, 0), width=2)
    phase = str(ep.frames["phase"][k])
    draw.rectangle((0, 0, 8 + 7 * len(phase), 14), fill=(0, 0, 0))
    draw.text((4, 1), phase, fill=(255, 255, 255))
    return np.asarray(img)


def save_route_figure(ep: Episode, path: str | os.PathLike, strip: int = 5) -> Path:
    path = Path(path)
    fig = plt.figure(figsize=(14, 11), dpi=100)
    try:  # a damaged route fails while it is drawn: the figure is closed and no folder is made for it
        _draw_route(fig, ep, strip)
        path.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))
    finally:
        plt.close(fig)


def _draw_route(fig, ep: Episode, strip: int) -> None:
    ax = fig.add_axes([0.04, 0.33, 0.70, 0.62])
    draw_world(ep.world, ax, labels=True)
    f = ep.frames
    x, y, phases = f["x"], f["y"], f["phase"]
    for i in range(len(x) - 1):
        ax.plot(x[i:i + 2], y[i:i + 2], color=PHASE_COLORS[str(phases[i])], lw=3.0, solid_capstyle="round")
    ref = ep.reference_path
    ax.plot(ref[:, 0], ref[:, 1], color="k", lw=0.8, ls=":", label="reference path")
    pad = 35.0
    ax.set_xlim(min(x.min(), ref[:, 0].min()) - pad, max(x.max(), ref[:, 0].max()) + pad)
    ax.set_ylim(min(y.min(), ref[:, 1].min()) - pad, max(y.max(), ref[:, 1].max()) + pad)
    ax.set_title(f"{ep.route_id} ({ep.meta['spec']['task']}): {ep.plans[0].instruction}", fontsize=10, wrap=True)
    legend = fig.add_axes([0.80, 0.56, 0.18, 0.2])
    legend.axis("off")
    used = [p for p in PHASES if p in set(map(str, phases))]
    for i, p in enumerate(used):
        legend.plot([0, 0.2], [1 - i * 0.1] * 2, color=PHASE_COLORS[p], lw=4)
        legend.text(0.25, 1 - i * 0.1, p, va="center")
    legend.set_xlim(0, 1)
    legend.set_ylim(0, 1.05)
    plans = "\n".join(f"{i + 1}. {p.instruction}" for i, p in enumerate(ep.plans))
    fig.text(0.80, 0.53, "instructions:\n" + plans, fontsize=7, va="top", wrap=True)
    picks = np.linspace(0, ep.n_frames - 1, strip).astype(int)
    for j, k in enumerate(picks):
        a = fig.add_axes([0.02 + j * (0.96 / strip), 0.03, 0.96 / strip - 0.01, 0.26])
        a.imshow(_frame_with_target(ep, int(k)))
        a.set_axis_off()
        a.set_title(f"frame {k} ({f['travel'][k]:.0f} m)", fontsize=8)
