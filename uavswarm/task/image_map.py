"""A map from a picture (``map=image``): a PNG or JPEG read with imageio.

The image is turned to grey (the mean of its colour channels; alpha is ignored) and a pixel is
**dark**, an obstacle, when its grey level is below half the full scale of its type (128 of 255
for 8-bit images, 0.5 for float ones). One pixel is one cell, or with ``cell_pixels=k`` one
``k x k`` block is one cell, an obstacle when most (more than half) of its pixels are dark; the
blocks at the right and bottom edges may be smaller and count their own pixels. Row 0 is the
top of the image. imageio is imported only here (``pip install 'uavswarm[geo]'``).
"""

from __future__ import annotations

import math
from pathlib import Path

from uavswarm.errors import MapError
from uavswarm.task.maps import MAX_MAP_CELLS, Map, make_map

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
MAX_IMAGE_PIXELS = 64 * 1024 * 1024
OPTION_KEYS = ("cell_pixels",)


def _imageio():
    try:
        import imageio.v3 as iio
    except ImportError:
        raise MapError("map=image needs imageio: pip install 'uavswarm[geo]'") from None
    return iio


def image_grid(path: str | Path, cell_pixels=1) -> list[str]:
    """The grid rows of the image at ``path`` (see the module docstring for the rule)."""
    import numpy as np

    path = Path(path)
    if isinstance(cell_pixels, bool) or not isinstance(cell_pixels, int) or cell_pixels < 1:
        raise MapError(f"map.cell_pixels must be a positive integer, got {cell_pixels!r}")
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise MapError(f"{path}: unknown image format {path.suffix or '(no suffix)'!r}; use .png, .jpg or .jpeg")
    if not path.is_file():
        raise MapError(f"map file not found: {path}")
    iio = _imageio()
    try:
        shape = tuple(iio.improps(path).shape)
    except Exception as error:  # imageio raises plugin-specific errors for a corrupt file
        raise MapError(f"cannot read image {path}: {type(error).__name__}: {error}") from None
    if len(shape) not in (2, 3):
        raise MapError(f"{path}: not a single still image (shape {shape})")
    height, width = shape[0], shape[1]
    cells = math.ceil(height / cell_pixels) * math.ceil(width / cell_pixels)
    if height * width > MAX_IMAGE_PIXELS or cells > MAX_MAP_CELLS:
        raise MapError(
            f"{path}: {height}x{width} pixels make {cells} cells at cell_pixels={cell_pixels}; maps have at most "
            f"{MAX_MAP_CELLS} (1024 x 1024): raise map.cell_pixels"
        )
    try:
        pixels = np.asarray(iio.imread(path))
    except Exception as error:
        raise MapError(f"cannot read image {path}: {type(error).__name__}: {error}") from None
    if pixels.ndim == 3:
        channels = pixels.shape[2]
        colour = pixels[:, :, : 3 if channels >= 3 else 1]
        grey = colour.astype(np.float64).mean(axis=2)
    else:
        grey = pixels.astype(np.float64)
    full = float(np.iinfo(pixels.dtype).max) if np.issubdtype(pixels.dtype, np.integer) else 1.0
    if pixels.dtype == np.bool_:
        full = 1.0
    dark = grey < 0.5 * full
    k = cell_pixels
    rows, cols = math.ceil(height / k), math.ceil(width / k)
    pad = ((0, rows * k - height), (0, cols * k - width))
    dark_count = np.pad(dark, pad).reshape(rows, k, cols, k).sum(axis=(1, 3))
    pixel_count = np.pad(np.ones_like(dark), pad).reshape(rows, k, cols, k).sum(axis=(1, 3))
    obstacle = 2 * dark_count > pixel_count  # most of the block's own pixels are dark
    return ["".join("#" if o else "." for o in row) for row in obstacle]


def image_map(path: str | Path, n_uavs: int = 1, *, name: str | None = None, starts=None, cell_pixels=1) -> Map:
    """The :class:`Map` of the image at ``path``; ``starts`` as for any map."""
    if path in (None, "", "???"):
        raise MapError("map=image needs the picture: map.path=FILE (.png or .jpg)")
    rows = image_grid(path, cell_pixels)
    return make_map(name or Path(path).stem, rows, n_uavs, starts)


def image_map_from_options(name, path, n_uavs: int, starts, options: dict) -> Map:
    """``map=image`` from the map group's keys (an unknown key is one error)."""
    unknown = sorted(set(options) - set(OPTION_KEYS))
    if unknown:
        raise MapError(f"unknown key(s) in map: {', '.join(unknown)} (map=image takes {', '.join(OPTION_KEYS)})")
    cell_pixels = options.get("cell_pixels")
    return image_map(path, n_uavs, name=name, starts=starts, cell_pixels=1 if cell_pixels is None else cell_pixels)
