"""``rivervln report RUN --out report.html``: one self-contained HTML page of an ``eval closed-loop`` folder.

The page holds, from ``RUN/eval_info.json``, the episode records and the maps (:mod:`.report_inputs`: every
number it shows is one the records make, recomputed from them; a record or an ``eval_info.json`` that
disagrees with them is a :class:`~.report_inputs.ReportError`):

- the success rate per task (the evaluation's groups) and method, with the trial count and a 95 % Wilson
  interval (:func:`~rivervln.evaluation.intervals.wilson_interval`), and each method over all its trials;
- the failure reasons per method (:mod:`.failure_reasons`; the page's legend states the rules);
- every episode: its outcome, its phase timeline (:mod:`.phase_timeline`: the agent's reported phase against
  the true phase, an inline SVG) and its map where the evaluation drew one, inlined as a base64 PNG.

Nothing is fetched: the CSS is inline, the images are data URIs, there is no script. The file is written
atomically: it appears whole, or the path keeps what it had.
"""

from __future__ import annotations

import base64
import re
from dataclasses import dataclass
from html import escape
from pathlib import Path

from rivervln.evaluation.failure_reasons import FAILURE_REASONS, RULES, failure_reason, stop_offset
from rivervln.evaluation.intervals import wilson_interval
from rivervln.evaluation.phase_timeline import phase_legend, timeline_svg
from rivervln.evaluation.report_inputs import (
    check_aggregates,
    check_inputs_records,
    check_no_other_records,
    missing_maps,
    read_info,
    read_map,
    read_record,
)
from rivervln.utils.atomic import atomic_write

STYLE = """
body { font-family: system-ui, sans-serif; margin: 24px; color: #222; max-width: 1100px; }
h1 { font-size: 22px; } h2 { font-size: 18px; margin-top: 32px; } h3 { font-size: 14px; margin: 18px 0 4px; }
table { border-collapse: collapse; margin: 8px 0; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
thead th { background: #f0f0f0; } tr.pooled td { font-weight: bold; background: #fafafa; }
.legend { font-size: 12px; color: #444; } .legend li { margin: 2px 0; }
ul.phase-legend { list-style: none; padding: 0; display: flex; flex-wrap: wrap; gap: 14px; }
.swatch { display: inline-block; width: 14px; height: 10px; margin-right: 5px; border: 1px solid #999; }
section.episode { border-top: 1px solid #ddd; padding-top: 6px; }
section.episode p { margin: 2px 0; font-size: 13px; }
p.note { background: #fff4e0; border: 1px solid #e0a040; padding: 6px 10px; font-size: 13px; }
img.map { max-width: 100%; height: auto; border: 1px solid #ccc; }
svg.timeline { max-width: 100%; height: auto; display: block; }
"""


@dataclass
class Episode:
    """What the page shows of one episode (its record is not kept)."""

    method: str
    group: str
    episode_id: str
    instruction: str
    outcome: str | None  # the record's outcome reason
    success: bool
    failure: str | None  # one of FAILURE_REASONS, None for a success
    offset: float  # m from the expert's stop point along the reference (failure_reasons.stop_offset)
    timeline: str  # the inline SVG
    map_png: bytes | None

    @property
    def anchor(self) -> str:
        return re.sub(r"[^A-Za-z0-9_-]", "-", f"ep-{self.method}-{self.episode_id}")


@dataclass
class ReportSummary:
    path: Path
    methods: int
    episodes: int
    maps: int
    timelines: int
    size: int  # bytes
    missing_maps: int = 0  # episodes without a map (the page names them)

    def line(self) -> str:
        missing = f" ({self.missing_maps} episodes without one, named in the page)" if self.missing_maps else ""
        return (f"report of {self.episodes} episodes of {self.methods} method(s): SR and failure tables, "
                f"{self.timelines} phase timelines, {self.maps} maps{missing} ({self.size / 1024:.0f} kB) "
                f"-> {self.path}")


def collect(run: Path) -> list[Episode]:
    """Every episode ``RUN/eval_info.json`` lists, read and checked (a :class:`ReportError` before any output):
    each record its row's and its own run's, no record unlisted, the aggregates the records' sums
    (:mod:`.report_inputs`). What the page shows comes from each record's row as its run makes it."""
    info = read_info(run)
    check_inputs_records(run, info["per_episode"])
    check_no_other_records(run, info["per_episode"])
    episodes, truths, made = [], [], {}
    for row in info["per_episode"]:
        record, truth = read_record(run, row, made)
        truths.append(truth)
        episodes.append(Episode(truth["method"], truth["group"], truth["episode_id"], record.instruction,
                                record.outcome.reason, truth["success"], failure_reason(record, truth["success"]),
                                stop_offset(record), timeline_svg(record),
                                read_map(run, truth["method"], truth["episode_id"])))
    check_aggregates(run, info, truths)
    return episodes


def _order(values) -> list:
    return list(dict.fromkeys(values))


def _num(value) -> str:
    return f'<td class="num">{value}</td>'


def sr_table(episodes: list[Episode]) -> str:
    """SR per task and method, and per method over all its trials: trials, successes, SR, Wilson 95 %."""
    head = "".join(f"<th>{h}</th>" for h in ("task", "method", "trials", "successes", "SR", "95 % interval (Wilson)"))
    rows = []
    groups = [(g, m) for g in _order(e.group for e in episodes) for m in _order(e.method for e in episodes)]
    for (group, method), pooled in [(gm, False) for gm in groups] + [((None, m), True)
                                                                      for m in _order(e.method for e in episodes)]:
        trials = [e for e in episodes if e.method == method and (pooled or e.group == group)]
        if not trials:
            continue
        k, n = sum(e.success for e in trials), len(trials)
        lo, hi = wilson_interval(k, n)
        rows.append(f'<tr{" class=pooled" if pooled else ""}><td>{"all tasks" if pooled else escape(group)}</td>'
                    f"<td>{escape(method)}</td>{_num(n)}{_num(k)}{_num(f'{k / n:.2f}')}"
                    f"{_num(f'{lo:.2f}–{hi:.2f}')}</tr>")
    return f'<table id="sr-table"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'


def failure_table(episodes: list[Episode]) -> str:
    """Per method: trials, failures and how many of them failed for each reason."""
    head = "".join(f"<th>{escape(h)}</th>" for h in ("method", "trials", "failures", *FAILURE_REASONS))
    rows = []
    for method in _order(e.method for e in episodes):
        mine = [e for e in episodes if e.method == method]
        counts = [sum(e.failure == r for e in mine) for r in FAILURE_REASONS]
        rows.append(f"<tr><td>{escape(method)}</td>{_num(len(mine))}{_num(sum(not e.success for e in mine))}"
                    + "".join(_num(c) for c in counts) + "</tr>")
    legend = "".join(f"<li><b>{escape(r)}</b>: {escape(rule)}</li>" for r, rule in RULES.items())
    return (f'<table id="failure-table"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'
            f'<p class="legend">Each failed episode has one reason, the first of these that holds:</p>'
            f'<ol class="legend failure-legend">{legend}</ol>')


def _detail(e: Episode) -> str:
    if e.failure not in FAILURE_REASONS[:2]:
        return ""
    return f"{abs(e.offset):.1f} m {'past' if e.offset > 0 else 'before'} the expert's stop point"


def episode_table(episodes: list[Episode]) -> str:
    head = "".join(f"<th>{h}</th>" for h in ("episode", "method", "task", "outcome", "success", "failure reason",
                                             "where it ended"))
    rows = [f'<tr><td><a href="#{e.anchor}">{escape(e.episode_id)}</a></td><td>{escape(e.method)}</td>'
            f"<td>{escape(e.group)}</td><td>{escape(str(e.outcome))}</td><td>{'yes' if e.success else 'no'}</td>"
            f"<td>{escape(e.failure or '')}</td><td>{escape(_detail(e))}</td></tr>" for e in episodes]
    return f'<table id="episode-table"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'


def episode_section(e: Episode) -> str:
    verdict = "success" if e.success else f"failed: {e.failure}"
    img = ("" if e.map_png is None else
           f'<figure><img class="map" alt="map of {escape(e.episode_id)} ({escape(e.method)})" '
           f'src="data:image/png;base64,{base64.b64encode(e.map_png).decode("ascii")}"></figure>')
    return (f'<section class="episode" id="{e.anchor}"><h3>{escape(e.method)} · {escape(e.episode_id)} '
            f"({escape(e.group)}): {escape(verdict)}</h3><p>{escape(e.instruction)}</p>"
            f"<p>outcome: {escape(str(e.outcome))}</p>{e.timeline}{img}</section>")


def maps_note(episodes: list[Episode]) -> str:
    """A visible note naming the episodes without a map ("" where every episode has one)."""
    missing = missing_maps([{"method": e.method, "episode_id": e.episode_id} for e in episodes],
                           {(e.method, e.episode_id) for e in episodes if e.map_png is not None})
    if not missing:
        return ""
    names = ", ".join(f"{escape(m)} · {escape(ep)}" for m, ep in missing)
    return (f'<p class="note" id="missing-maps"><b>No map for {len(missing)} of {len(episodes)} episodes:</b> '
            f"{names}. <code>eval closed-loop --videos N</code> draws the maps of the first N episodes of each "
            f"task (none without it); a map it drew that is listed here is missing from "
            f"<code>media/&lt;method&gt;/</code> (deleted or moved since).</p>")


def build_page(run: Path, episodes: list[Episode]) -> str:
    title = f"rivervln closed-loop report: {Path(run).name or run}"
    methods = _order(e.method for e in episodes)
    sections = "".join(f"<h2>Episodes of {escape(m)}</h2>" + "".join(episode_section(e) for e in episodes
                                                                        if e.method == m) for m in methods)
    return (f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{escape(title)}</title>'
            f"<style>{STYLE}</style></head><body><h1>{escape(title)}</h1>"
            f"<p>{len(episodes)} episodes of {len(methods)} method(s) from <code>{escape(str(run))}</code> "
            f"(eval_info.json, the episode records and their maps).</p>{maps_note(episodes)}"
            f'<h2 id="sr">Success rate per task</h2>{sr_table(episodes)}'
            f'<p class="legend">SR: every stage done, the terminal condition met, no contact (docs/closed_loop.md). '
            f"The interval is Wilson's score interval at 95 %.</p>"
            f'<h2 id="failures">Failure reasons</h2>{failure_table(episodes)}'
            f'<h2 id="episodes">Episodes</h2>{episode_table(episodes)}'
            f'<h2 id="timelines">Phase timelines and maps</h2><p class="legend">Each strip: the agent\'s reported '
            f"phase (top) against the phase oracle's true phase (bottom) over the episode's time; each "
            f"observation's phase holds until the next.</p>{phase_legend()}{sections}</body></html>\n")


def write_report(run: str | Path, out: str | Path) -> ReportSummary:
    """Read ``run`` (every input checked first), then write the page to ``out`` atomically."""
    run, out = Path(run), Path(out)
    episodes = collect(run)
    page = build_page(run, episodes).encode("utf-8")
    atomic_write(out, lambda tmp: tmp.write_bytes(page))
    maps = sum(e.map_png is not None for e in episodes)
    return ReportSummary(out, len({e.method for e in episodes}), len(episodes), maps, len(episodes), len(page),
                         len(episodes) - maps)
