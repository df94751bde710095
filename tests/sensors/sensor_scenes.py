"""Hand-built worlds for camera and renderer tests."""

import numpy as np

from rivervln.world import Branch, World, WorldObject
from rivervln.world.features import opening_layout


def straight_world(objects, length=220.0, width=40.0, seed=0, family="rural"):
    """A straight channel along +x from (0, 0), with hand-placed objects (ids = list order)."""
    xs = np.arange(0.0, length + 1e-9, 1.0)
    branch = Branch(0, None, None, np.stack([xs, np.zeros_like(xs)], -1), np.full(len(xs), width))
    objs = [WorldObject(i, **spec) for i, spec in enumerate(objects)]
    return World(seed, family, (branch,), tuple(objs), (5.0, 0.0, 0.0), {})


def bridge_specs(x, width=40.0, openings=3, pier=2.0, clearance=4.0, thickness=4.0):
    """A bridge across the straight channel at x, with its opening objects."""
    layout = opening_layout(width, openings, pier, [1.0] * 4)
    piers = [[(layout[i][0] - layout[i][1] / 2 + layout[i + 1][0] + layout[i + 1][1] / 2) / 2, pier]
             for i in range(len(layout) - 1)]
    sides = {1: ["middle"], 2: ["left", "right"], 3: ["left", "middle", "right"]}[len(layout)]
    specs = [dict(category="bridge", pose=(x, 0.0, 0.0), size=(thickness, width + 8, clearance + 1), shape="beam",
                  attributes={"color": "red", "count": len(layout)}, s=x,
                  geometry={"piers": piers, "clearance": clearance, "span": width})]
    for i, (d, w) in enumerate(layout):
        specs.append(dict(category="bridge_opening", pose=(x, d, 0.0), size=(thickness, w, clearance), shape="beam",
                          attributes={"side": sides[i], "index": i + 1, "count": len(layout)}, parent=0, s=x, d=d))
    return specs


