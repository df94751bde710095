"""Reading the report's HTML back with the standard library: its tables by id, its images, its SVG strips;
and the tiny real evaluation run the report tests read."""

import shutil
from html.parser import HTMLParser
from pathlib import Path


def make_run(out: Path, methods: list[str]) -> Path:
    """One Val Right trial of each (checkpoint-free) method into ``out``, a map each: the real command's
    library call."""
    from rivervln.closed_loop import episode_specs
    from rivervln.evaluation.closed_loop_eval import evaluate_closed_loop
    from rivervln.evaluation.closed_loop_jobs import resolve_checkpoints

    evaluate_closed_loop(resolve_checkpoints(None, methods), {"right": episode_specs("val", ["right"], 1)}, out,
                         workers=1, videos=1, progress=False)
    return out


def copy_run(run: Path, tmp_path: Path) -> Path:
    """The run without its GIFs (the report reads none), to break."""
    return Path(shutil.copytree(run, tmp_path / "run", ignore=shutil.ignore_patterns("*.gif")))


class PageParser(HTMLParser):
    """Collects every ``<table id=...>`` as rows of cell texts, every ``<img>``'s attributes, every
    ``<svg class="timeline">`` with its rects' attributes, the section ids, the link targets and any tag
    that would fetch or run something (``script``, ``link``, ``iframe``, a remote ``src``/``href``)."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.tables, self.images, self.timelines, self.sections, self.links, self.remote = {}, [], [], [], [], []
        self._table = self._row = self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if (a.get(key) or "").startswith(("http:", "https:", "//", "file:")):
                self.remote.append((tag, a[key]))
        if tag in ("script", "link", "iframe", "object", "embed"):
            self.remote.append((tag, a))
        if tag == "table":
            self._table = self.tables.setdefault(a.get("id"), [])
        elif tag == "tr" and self._table is not None:
            self._row = []
            self._table.append(self._row)
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "img":
            self.images.append(a)
        elif tag == "svg" and "timeline" in (a.get("class") or ""):
            self.timelines.append({"attrs": a, "rects": []})
        elif tag == "rect" and self.timelines:
            self.timelines[-1]["rects"].append(a)
        elif tag == "section":
            self.sections.append(a.get("id"))
        elif tag == "a" and a.get("href", "").startswith("#"):
            self.links.append(a["href"][1:])

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None
        elif tag == "tr":
            self._row = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def parse_page(text: str) -> PageParser:
    parser = PageParser()
    parser.feed(text)
    parser.close()
    return parser


def table_dicts(rows: list[list[str]]) -> list[dict]:
    """A table's body rows keyed by its header row."""
    head, *body = rows
    return [dict(zip(head, r, strict=True)) for r in body]
