"""Pictures of a closed-loop episode: a top-down map (trajectory coloured by the online phase, the
reference path, the decisions' W3 anchors, contact marked) and an animated camera view with the
grounded box and the online / true phase written on each frame (GIF, written with Pillow)."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image, ImageDraw  # noqa: E402

from rivervln.closed_loop.record import EpisodeRecord, ObservationEntry  # noqa: E402
from rivervln.evaluation.phase_colors import PHASE_COLORS  # noqa: E402
from rivervln.sensors.overlay import overlay_font  # noqa: E402
from rivervln.utils.atomic import atomic_write  # noqa: E402
from rivervln.world import World  # noqa: E402
from rivervln.world.plot import draw_world  # noqa: E402


def save_episode_map(world: World, record: EpisodeRecord, path: str | os.PathLike) -> Path:
    path = Path(path)
    fig, ax = plt.subplots(figsize=(12, 8.5), dpi=100)
    draw_world(world, ax, labels=True, centerlines=False)
    ref = record.reference_path
    ax.plot(ref[:, 0], ref[:, 1], color="black", ls=":", lw=1.6, label="reference (expert)")
    obs = record.observations
    pts = np.array([o.pose[:2] for o in obs])
    for a, b, o in zip(pts[:-1], pts[1:], obs[1:], strict=True):
        ax.plot([a[0], b[0]], [a[1], b[1]], color=PHASE_COLORS[o.phase or o.true_phase], lw=2.6,
                solid_capstyle="round")
    which = "online" if any(o.phase for o in obs) else "true"  # agents without a phase: the oracle's
    for ph in dict.fromkeys(o.phase or o.true_phase for o in obs):
        ax.plot([], [], color=PHASE_COLORS[ph], lw=3, label=f"{which} phase: {ph}")
    w3 = np.array([d["waypoints"][2] for d in record.decisions])
    if len(w3):
        ax.scatter(w3[:, 0], w3[:, 1], s=9, color="#e0218a", zorder=5, label="W3 anchors")
    traj = record.trajectory
    end = traj[-1]
    reason = record.outcome.reason
    if record.contact:
        ax.scatter([end[0]], [end[1]], marker="X", s=160, color="red", zorder=6, label=reason)
    else:
        ax.scatter([end[0]], [end[1]], marker="o", s=70, color="white", edgecolor="black", zorder=6, label="end")
    lo, hi = np.minimum(ref.min(0), traj[:, :2].min(0)) - 25, np.maximum(ref.max(0), traj[:, :2].max(0)) + 25
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    m = record.metrics
    ax.set_title(f"{record.episode_id} ({record.task}): {reason}"
                 + (f", success {m['success']}, SCR {m['scr']:.2f}" if m else "") + f"\n{record.instruction}",
                 fontsize=10)
    ax.legend(loc="lower right", fontsize=7)
    fig.tight_layout()
    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, format="png"))
    finally:
        plt.close(fig)


def world_map_png(world: World, reference_path: np.ndarray, size_px: int = 800) -> bytes:
    """The world's top-down map with the expert's path, as PNG bytes (the live view's /map)."""
    import io

    fig, ax = plt.subplots(figsize=(size_px / 100, size_px / 100), dpi=100)
    draw_world(world, ax, labels=False, centerlines=False)
    ref = np.asarray(reference_path)
    ax.plot(ref[:, 0], ref[:, 1], color="black", ls=":", lw=1.6)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def annotated_frame(rgb: np.ndarray, obs: ObservationEntry) -> Image.Image:
    img = Image.fromarray(rgb)
    draw = ImageDraw.Draw(img)
    w, h = img.size
    if obs.grounded_box is not None:
        x0, y0, x1, y1 = obs.grounded_box
        draw.rectangle([x0 * w, y0 * h, x1 * w, y1 * h], outline="#00ff66" if obs.grounding_correct else "#ff3030",
                       width=3)
        label = obs.grounded_label or "?"
        draw.text((x0 * w + 3, max(y0 * h - 14, 0)), label, fill="#ffffff", font=overlay_font(12))
    font = overlay_font(14)
    draw.rectangle([0, 0, w, 40], fill=(0, 0, 0))
    draw.text((6, 3), f"t {obs.t:6.1f} s   phase: {obs.phase}", fill="#ffffff", font=font)
    draw.text((6, 21), f"true phase: {obs.true_phase}", fill="#b0b0b0", font=font)
    return img


def save_episode_gif(record: EpisodeRecord, images: list[np.ndarray], path: str | os.PathLike, every: int = 2,
                     fps: float = 8.0) -> Path:
    """Every ``every``-th observation as a GIF frame; raises ValueError without images."""
    if not images:
        raise ValueError("no images recorded; run the episode with record_images=True")
    path = Path(path)
    frames = [annotated_frame(img, o) for img, o in zip(images[::every], record.observations[::every],
                                                         strict=False)]
    return atomic_write(path, lambda tmp: frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                                                         duration=int(1000 / fps), loop=0))
