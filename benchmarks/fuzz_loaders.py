"""Fuzz the loaders: mutated world files through ``load_world`` and mutated dataset manifests through
``RiverVLNDataset`` (and each listed episode's file), each case bounded to 5 s. Every case must load or
raise one of rivervln's named errors; a traceback of any other kind, or a case past its bound, is a
failure (exit 1). Mutations: a leaf replaced by junk (NaN, ±inf, 1e300, negatives, wrong types,
absolute and ``..`` paths), a key deleted, a list emptied, the file truncated, bytes flipped.

Run: python benchmarks/fuzz_loaders.py [--cases 2000] [--seed 0]
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import shutil
import signal
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

from rivervln.data import RiverVLNDataset, build_dataset
from rivervln.errors import RiverVLNError
from rivervln.world import load_world, sample_world

JUNK = [math.nan, math.inf, -math.inf, 1e300, -1.0, 0, 2**70, "", "x", None, True, [], {}, [1.0], {"a": 1},
        "/etc/passwd", "../../outside", "a" * 5000]
BOUND_S = 5


class CaseTimeout(Exception):
    pass


def _alarm(signum, frame):
    raise CaseTimeout


def _paths(d, path=()):
    yield path
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, (*path, k))
    elif isinstance(d, list):
        for i, v in enumerate(d[:50]):  # the first points of a long list are enough
            yield from _paths(v, (*path, i))


def _mutate(data, rng: np.random.Generator):
    """A deep copy of ``data`` with 1-3 structural mutations."""
    data = copy.deepcopy(data)
    paths = [p for p in _paths(data) if p]
    for _ in range(int(rng.integers(1, 4))):
        path = paths[int(rng.integers(len(paths)))]
        parent = data
        try:
            for key in path[:-1]:
                parent = parent[key]
            kind = rng.random()
            if kind < 0.7:
                parent[path[-1]] = JUNK[int(rng.integers(len(JUNK)))]
            elif kind < 0.85 and isinstance(parent, dict):
                del parent[path[-1]]
            elif isinstance(parent[path[-1]], list):
                parent[path[-1]] = []
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed the path
    return data


def _text(data, rng: np.random.Generator) -> bytes:
    raw = json.dumps(data, allow_nan=True).encode()
    kind = rng.random()
    if kind < 0.1:
        return raw[: int(rng.integers(len(raw)))]
    if kind < 0.2:
        b = bytearray(raw)
        for k in rng.integers(len(b), size=3):
            b[k] = int(rng.integers(256))
        return bytes(b)
    return raw


def _case(fn) -> tuple[str, float]:
    start = time.perf_counter()
    signal.alarm(BOUND_S)
    try:
        fn()
        outcome = "loaded"
    except RiverVLNError as e:
        outcome = f"named {type(e).__name__}"
    except CaseTimeout:
        outcome = "FAILED timeout"
    except Exception as e:  # noqa: BLE001 - the point of the fuzz: any other exception is a failure
        outcome = f"FAILED {type(e).__name__}: {str(e)[:100]}"
    finally:
        signal.alarm(0)
    return outcome, time.perf_counter() - start


def _read_dataset(root: Path) -> None:
    ds = RiverVLNDataset(root)
    for ep in ds.episodes():
        _ = ep.meta, ep.world


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=2000, help="cases per loader")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    signal.signal(signal.SIGALRM, _alarm)
    results: dict[str, Counter] = {"world": Counter(), "manifest": Counter()}
    slowest = {"world": 0.0, "manifest": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        world = json.loads(json.dumps(sample_world(0).to_dict()))
        for _ in range(args.cases):
            path = tmp / "w.json"
            path.write_bytes(_text(_mutate(world, rng), rng))
            outcome, dt = _case(lambda p=path: load_world(p))
            results["world"][outcome] += 1
            slowest["world"] = max(slowest["world"], dt)
        root = tmp / "d"
        build_dataset(root, "tiny", progress=False)
        manifest = json.loads((root / "dataset.json").read_text())
        pristine = (root / "dataset.json").read_bytes()
        for _ in range(args.cases):
            (root / "dataset.json").write_bytes(_text(_mutate(manifest, rng), rng))
            outcome, dt = _case(lambda: _read_dataset(root))
            results["manifest"][outcome] += 1
            slowest["manifest"] = max(slowest["manifest"], dt)
            stray = [p for p in tmp.iterdir() if p.name not in ("w.json", "d")]
            if stray:
                results["manifest"]["FAILED wrote outside the dataset"] += 1
                for p in stray:
                    shutil.rmtree(p) if p.is_dir() else p.unlink()
        (root / "dataset.json").write_bytes(pristine)
    failed = 0
    for loader, counts in results.items():
        print(f"{loader}: {sum(counts.values())} cases, slowest {slowest[loader] * 1000:.0f} ms (bound {BOUND_S} s)")
        for outcome, n in counts.most_common():
            print(f"  {n:5d}  {outcome}")
            failed += n if outcome.startswith("FAILED") else 0
    print("every case loaded or raised a named error" if not failed else f"{failed} FAILED case(s)")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
