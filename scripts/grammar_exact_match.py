"""Exact-match and refusals of the rule decomposer on the grammar's instructions of paper builds, without
building them (no rendering): each route's world and route from its spec, as the build draws them.

    python scripts/grammar_exact_match.py [SEED ...]        # default: seeds 0-5

Prints one line per seed and split: instructions, exact-match, refusals; exits 1 if any is not exact.
"""

from __future__ import annotations

import sys
import warnings
from collections import Counter

from rivervln.data.builder import plan_routes
from rivervln.data.episode import route_instructions, sample_episode
from rivervln.language import UnreadableInstruction, decompose


def main(seeds: list[int]) -> int:
    bad = 0
    for seed in seeds:
        total, exact, refused = Counter(), Counter(), Counter()
        for spec in plan_routes("paper", seed):
            world, route, _ = sample_episode(spec)
            for gt in route_instructions(spec, world, route):
                total[spec.split] += 1
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        got = decompose(gt.instruction)
                except UnreadableInstruction:
                    refused[spec.split] += 1
                    continue
                exact[spec.split] += got.to_dict() == gt.to_dict()
        for split in sorted(total):
            print(f"seed {seed} {split}: {total[split]} instructions, exact-match {exact[split] / total[split]:.3f}, "
                  f"{refused[split]} refused", flush=True)
            bad += total[split] - exact[split]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main([int(s) for s in sys.argv[1:]] or list(range(6))))
