"""An episode's phases over time as an inline SVG strip: the agent's reported phase above the oracle's true
phase, one coloured bar per run of equal phases (:data:`~rivervln.evaluation.phase_colors.PHASE_COLORS`),
grey where the agent reported none, and a time axis in episode seconds. Plain SVG, no script: a browser
shows it as it is, and each bar's ``<title>`` names its phase and times."""

from __future__ import annotations

import math
from html import escape

from rivervln.closed_loop.record import EpisodeRecord, ObservationEntry
from rivervln.evaluation.phase_colors import PHASE_COLORS

NOT_REPORTED = "#e6e6e6"  # the agent lane where the agent reported no phase (the expert, the floors)
WIDTH, LABEL, LANE, GAP, AXIS = 900, 96, 16, 4, 18  # px: strip width, lane-label column, lane height, gaps
LANES = (("agent", "reported phase"), ("truth", "true phase"))


Run = tuple[float, float, str | None]  # start s, end s, phase (None: not reported)


def phase_runs(observations: list[ObservationEntry], end_t: float, agent: bool) -> list[Run]:
    """(start s, end s, phase) of each run of equal phases: the agent's reported phase (``agent``, None where
    it reported none) or the oracle's; an observation's phase holds until the next observation, the last
    one's until ``end_t``."""
    runs: list[list] = []
    for i, o in enumerate(observations):
        phase = o.phase if agent else o.true_phase
        t1 = observations[i + 1].t if i + 1 < len(observations) else max(end_t, o.t)
        if runs and runs[-1][2] == phase:
            runs[-1][1] = t1
        else:
            runs.append([o.t, t1, phase])
    return [(float(a), float(b), p) for a, b, p in runs]


def _tick_step(span: float) -> float:
    """A round tick spacing (1, 2 or 5 times a power of ten) giving at most about ten ticks over ``span`` s."""
    raw = max(span, 1e-9) / 10
    power = 10 ** math.floor(math.log10(raw))
    return next(m * power for m in (1, 2, 5, 10) if m * power >= raw)


def timeline_svg(record: EpisodeRecord) -> str:
    """The record's phase timeline as one ``<svg>`` element (class ``timeline``)."""
    obs = record.observations
    end_t = max(float(record.duration_s), obs[-1].t if obs else 0.0)
    span = max(end_t, 1e-6)
    plot = WIDTH - LABEL - 8

    def x(t: float) -> float:
        return LABEL + plot * t / span

    height = len(LANES) * (LANE + GAP) + AXIS
    parts = [f'<svg class="timeline" xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {height}" '
             f'width="{WIDTH}" height="{height}" role="img" '
             f'aria-label="phase timeline of {escape(record.episode_id)}">']
    for lane, (key, label) in enumerate(LANES):
        y = lane * (LANE + GAP)
        parts.append(f'<text x="0" y="{y + LANE - 4}" font-size="11" fill="#333">{label}</text>')
        for t0, t1, phase in phase_runs(obs, end_t, agent=key == "agent"):
            fill = NOT_REPORTED if phase is None else PHASE_COLORS.get(phase, "#000000")
            name = "not reported" if phase is None else phase
            parts.append(f'<rect class="phase" data-lane="{key}" data-phase="{escape(name)}" x="{x(t0):.1f}" '
                         f'y="{y}" width="{max(x(t1) - x(t0), 0.5):.1f}" height="{LANE}" fill="{fill}">'
                         f'<title>{label}: {escape(name)}, {t0:.1f}-{t1:.1f} s</title></rect>')
    axis_y = len(LANES) * (LANE + GAP)
    parts.append(f'<line x1="{LABEL}" y1="{axis_y}" x2="{LABEL + plot}" y2="{axis_y}" stroke="#666"/>')
    step = _tick_step(span)
    for k in range(int(span / step) + 1):
        t = k * step
        parts.append(f'<line x1="{x(t):.1f}" y1="{axis_y}" x2="{x(t):.1f}" y2="{axis_y + 4}" stroke="#666"/>'
                     f'<text x="{x(t):.1f}" y="{axis_y + 15}" font-size="10" text-anchor="middle" '
                     f'fill="#444">{t:g}{" s" if k == 0 else ""}</text>')
    parts.append("</svg>")
    return "".join(parts)


def phase_legend() -> str:
    """The timelines' legend as HTML: one swatch per phase, and the agent lane's grey."""
    items = [(color, phase) for phase, color in PHASE_COLORS.items()] + [(NOT_REPORTED, "no phase reported")]
    return '<ul class="legend phase-legend">' + "".join(
        f'<li><span class="swatch" style="background:{c}"></span>{escape(name)}</li>' for c, name in items) + "</ul>"
