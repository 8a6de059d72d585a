"""Figures kept small: a matplotlib figure saved as a 256-colour PNG, written only when its pixels changed.

A line plot has a few dozen colours plus their anti-aliased blends; a palette of 256 keeps it as it looks at a
third of the size of matplotlib's RGBA file. The conversion is deterministic (no dithering, no time stamp), so a
figure made again from the same data is the same file and git sees no change.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

from PIL import Image


def palette_png(png: bytes) -> bytes:
    """
    A PNG as a 256-colour palette PNG (median cut, no dithering, no metadata).

    :param png: The bytes of a PNG
    """
    image = Image.open(io.BytesIO(png)).convert("RGB")
    small = image.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    out = io.BytesIO()
    small.save(out, format="PNG", optimize=True)
    return out.getvalue()


def save_figure(fig: Any, path: Path, **savefig_kwargs: Any) -> Path:
    """
    Save a matplotlib figure as a palette PNG (:func:`palette_png`), unless the file already holds the same image.

    :param fig: The figure
    :param path: A ``.png`` file
    :param savefig_kwargs: Passed to ``fig.savefig`` (``dpi``, ``bbox_inches``, ...)
    :return: ``path``
    """
    raw = io.BytesIO()
    fig.savefig(raw, format="png", metadata={"Software": None}, **savefig_kwargs)
    data = palette_png(raw.getvalue())
    path = Path(path)
    if not path.is_file() or path.read_bytes() != data:
        path.write_bytes(data)
    return path
