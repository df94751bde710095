"""The paper's statistics table (Table "Statistics of the RiverVLN benchmark") for a built dataset."""

from __future__ import annotations

from collections import Counter

from rivervln.data.format import SPLITS, DatasetFormatError
from rivervln.data.loader import RiverVLNDataset
from rivervln.tasks.splits import SPLIT_LABELS, TEST_UNSEEN, TRAIN, VAL

PAPER = {  # the paper's figures, for side-by-side reading
    TRAIN: (201, 88388, 22016, 804, 108.43, 5.94), VAL: (36, 13172, 3277, 144, 89.97, 5.38),
    TEST_UNSEEN: (23, 6776, 1688, 92, 72.22, 6.35), "total": (260, 108336, 26981, 1040, 102.67, 5.90),
}


def dataset_stats(ds: RiverVLNDataset) -> dict:
    rows, phase_counts, categories = {}, Counter(), set()
    total = {"routes": 0, "samples": 0, "rgb": 0, "instructions": 0, "length": 0.0, "phases": 0}
    phase_instances = boxes = 0
    for split in SPLITS:
        r = {"routes": 0, "samples": 0, "rgb": 0, "instructions": 0, "length": 0.0, "phases": 0}
        for ep in ds.episodes(split):
            s = ep.meta["summary"]
            r["routes"] += 1
            r["rgb"] += s["frames"]
            r["instructions"] += s["instructions"]
            r["samples"] += s["frames"] * s["instructions"]
            r["length"] += s["length_m"]
            r["phases"] += s["phases"]
            phase_instances += s["phases"] * s["instructions"]
            phase_counts.update(s["phase_names"] * s["instructions"])
            boxes += s["boxes"]
            listed = [ep.boxes(k) for k in range(ep.n_frames)]
            for frame in listed:
                categories.update(str(b.get("category")) for b in frame)
            _agrees(ep, s, sum(map(len, listed)))
        rows[split] = r
        for k in total:
            total[k] += r[k]
    rows["total"] = total
    return {"rows": rows, "phase_categories": len(phase_counts), "phase_instances": phase_instances,
            "object_categories": len(categories), "grounding_boxes": boxes, "phase_counts": dict(phase_counts)}


def _agrees(ep, summary: dict, n_boxes: int) -> None:
    """The summary (its types and numbers checked on load) counts what the route holds: the table adds it up."""
    held = {"frames": ep.n_frames, "boxes": n_boxes, "phase_names": ep.plans[0].names}
    wrong = [f"summary.{k} is {summary[k]!r:.60}, the route holds {v!r:.60}" for k, v in held.items()
             if summary[k] != v]
    if wrong:
        raise DatasetFormatError(f"{ep.dir / 'episode.json'}: {'; '.join(wrong)}; rebuild the route with "
                                 "`rivervln dataset build`")


def stats_markdown(stats: dict, with_paper: bool = True) -> str:
    paper_head = " Paper (routes / samples / RGB / instr. / len. / phases) |" if with_paper else ""
    lines = [
        "**Annotation statistics**", "",
        "| Annotation | Count | Annotation | Count |", "| --- | ---: | --- | ---: |",
        f"| Phase categories | {stats['phase_categories']} | Phase instances | {stats['phase_instances']:,} |",
        f"| Object categories | {stats['object_categories']} | Grounding boxes | {stats['grounding_boxes']:,} |",
        "", "**Dataset statistics**", "",
        "| Split | Routes | Samples | RGB | Instr. | Len. (m) | Phases |" + paper_head,
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |" + (" --- |" if with_paper else ""),
    ]
    for split in (*SPLITS, "total"):
        r = stats["rows"][split]
        n = max(r["routes"], 1)
        name = (SPLIT_LABELS | {"total": "Total"})[split]
        row = (f"| {name} | {r['routes']} | {r['samples']:,} | {r['rgb']:,} | {r['instructions']:,} | "
               f"{r['length'] / n:.2f} | {r['phases'] / n:.2f} |")
        if with_paper:
            p = PAPER[split]
            row += f" {p[0]} / {p[1]:,} / {p[2]:,} / {p[3]} / {p[4]:.2f} / {p[5]:.2f} |"
        lines.append(row)
    by_phase = ", ".join(f"{k} {v:,}" for k, v in sorted(stats["phase_counts"].items()))
    lines += ["", f"Phase instances by phase: {by_phase}"]
    return "\n".join(lines)
