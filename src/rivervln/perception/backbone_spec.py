"""What a backbone's name says, without torch: its input size, its column tokens and its feature size.

The name carries the input size and the columns (``efficientnet-lite0-256x144-cols8``), so feature
caches of different kinds never mix; a name is one spelling of one backbone (no ``cols0``, no leading
zeros: each would be a second cache of the same features), its sides ``MIN_SIDE`` to ``MAX_SIDE`` px and
its columns at most ``MAX_COLUMNS`` (``99999x99999`` would need some 480 GB), so a name refused here is
refused before any feature folder is made; :func:`feature_dim` is the width of the features it gives, what
a policy's ``visual_dim x visual_tokens`` must equal. The registry, the policy config and the CLI read
these without importing torch (its import costs the CLI about 2 s).
"""

from __future__ import annotations

import re

from rivervln.errors import RiverVLNError

# (width, height). Half of 512x288 in each axis: EfficientNet-Lite0 runs 2.9x faster there on 2 CPU cores
# (69 against 24 frames/s), which is what lets a closed-loop episode, one frame per metre of travel,
# run well above 20x real time (docs/models.md).
DEFAULT_INPUT_SIZE = (256, 144)
DEFAULT_COLUMNS = 8  # column tokens of the spatial variant: one per 32 px of a 256-px-wide input
DEFAULT_BACKBONE = f"efficientnet-lite0-{DEFAULT_INPUT_SIZE[0]}x{DEFAULT_INPUT_SIZE[1]}"
COLUMNS_BACKBONE = f"{DEFAULT_BACKBONE}-cols{DEFAULT_COLUMNS}"
POLICY_BACKBONE = COLUMNS_BACKBONE  # what the policies are trained and run on
CHANNELS = 1280  # EfficientNet-Lite0's last feature map: the features per visual token
MIN_SIDE = 32  # px: the network's stride, one cell of its feature map (smaller fails inside the network)
MAX_SIDE = 2048  # px: four times the 512-px frame's width; the stored frames hold no more detail than that
MAX_COLUMNS = 256  # column tokens: as many as a policy reads (PolicyConfig.visual_tokens is at most 256)
_NAME = re.compile(r"^efficientnet-lite0-(\d+)x(\d+)(?:-cols(\d+))?$")


class BackboneUnavailable(RiverVLNError):
    """A backbone's network or weights package is not installed, or its name is not one this rivervln
    knows."""


def backbone_name(input_size: tuple[int, int], columns: int) -> str:
    """The name of EfficientNet-Lite0 at ``input_size`` (width, height) px with ``columns`` column
    tokens (0: one pooled vector per frame); :class:`BackboneUnavailable` for a size or column count out
    of range."""
    w, h, columns = int(input_size[0]), int(input_size[1]), int(columns)
    if not (MIN_SIDE <= w <= MAX_SIDE and MIN_SIDE <= h <= MAX_SIDE):
        raise BackboneUnavailable(f"an EfficientNet-Lite0 input of {w}x{h} px is out of range: each side is "
                                  f"{MIN_SIDE} to {MAX_SIDE} px (e.g. {DEFAULT_BACKBONE})")
    if not 0 <= columns <= MAX_COLUMNS:
        raise BackboneUnavailable(f"{columns} column tokens are out of range: 1 to {MAX_COLUMNS} (-cols<C>), or none "
                                  f"for the pooled features (e.g. {COLUMNS_BACKBONE})")
    return f"efficientnet-lite0-{w}x{h}" + (f"-cols{columns}" if columns else "")


def backbone_name_for(visual_tokens: int) -> str:
    """The default backbone's name for a policy reading ``visual_tokens`` tokens per frame."""
    return backbone_name(DEFAULT_INPUT_SIZE, 0 if visual_tokens == 1 else visual_tokens)


def parse_backbone_name(name: str) -> tuple[tuple[int, int], int]:
    """((width, height) px, columns) of a backbone's name; :class:`BackboneUnavailable` otherwise (a
    name of another form, a size or column count out of range, another spelling of a known name)."""
    m = _NAME.match(str(name))
    if m is None:
        raise BackboneUnavailable(f"unknown backbone {str(name)[:80]!r}; known: efficientnet-lite0-<W>x<H>[-cols<C>], "
                                  f"e.g. {DEFAULT_BACKBONE} or {COLUMNS_BACKBONE}")
    if max(len(m[1]), len(m[2]), len(m[3] or "")) > 6:  # no int() of a thousand digits
        raise BackboneUnavailable(f"backbone {str(name)[:80]!r}: a number out of range (each side {MIN_SIDE} to "
                                  f"{MAX_SIDE} px, 1 to {MAX_COLUMNS} columns)")
    size, columns = (int(m[1]), int(m[2])), int(m[3] or 0)
    try:
        canonical = backbone_name(size, columns)
    except BackboneUnavailable as exc:
        raise BackboneUnavailable(f"backbone {name!r}: {exc}") from None
    if canonical != name:
        raise BackboneUnavailable(f"backbone {name!r} is spelled {canonical!r} (one name per backbone, so that its "
                                  "features are cached once)")
    return size, columns


def feature_dim(name: str) -> int:
    """The width of the features the named backbone gives per frame: CHANNELS per token."""
    return CHANNELS * max(parse_backbone_name(name)[1], 1)
