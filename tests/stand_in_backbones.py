"""Stand-in backbones (the pluggable interface: name, dim, tokens, frames -> features) for tests that
need features fast: channel means instead of EfficientNet-Lite0."""

import numpy as np


class MeanColour:
    """A stand-in backbone (pluggable interface): per-image channel means and a row/column gradient."""

    name = "mean-colour"
    dim = 5

    def __init__(self):
        self.calls = 0

    def __call__(self, images):
        self.calls += len(images)
        x = images.astype(np.float32) / 255.0
        h, w = x.shape[1] // 2, x.shape[2] // 2
        top_minus_bottom = x[:, :h].mean(axis=(1, 2, 3)) - x[:, h:].mean(axis=(1, 2, 3))
        return np.stack([*x.mean(axis=(1, 2)).T, top_minus_bottom, x[:, :, :w].mean(axis=(1, 2, 3))], 1)


class MeanColourColumns(MeanColour):
    """The stand-in with two column tokens (left half, right half of the image), token-major."""

    name = "mean-colour-cols2"
    dim = 10
    tokens = 2

    def __call__(self, images):
        w = images.shape[2] // 2
        return np.concatenate([super().__call__(images[:, :, :w]), super().__call__(images[:, :, w:])], 1)
