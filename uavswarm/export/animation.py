"""The swarm covering its map, one frame per cycle: a GIF, an MP4 where imageio's ffmpeg writer
(``imageio-ffmpeg``) is installed.

Frames are drawn with numpy straight into arrays, each cell ``scale`` pixels square (16, less
for maps over 50 cells a side, so a frame stays within about 800 pixels): free cells white,
obstacles dark, a visited cell tinted with the colour of the UAV that reached it first (the UAV
colours of ``paths.png``), each UAV's current cell a square of its full colour. Frame 0 shows
the starts, frame ``k`` the swarm after cycle ``k``: ``cycles + 1`` frames.

The frames use one small palette, so the GIF is written as palette images by Pillow (imageio's
own GIF backend) without the per-frame colour quantisation of an RGB write: a 100-cycle GIF takes
a few hundredths of a second. The MP4 goes through ``imageio.v3.imwrite``.
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.colors import to_rgb

from uavswarm.errors import UavswarmError
from uavswarm.export.flights import Flight
from uavswarm.task.plots import UAV_COLOURS

FREE = (255, 255, 255)
OBSTACLE = (45, 45, 45)
GRID_LINE = (210, 210, 210)
MAX_PIXELS = 800  # the longest side of a frame, past which cells shrink below 16 pixels
NEVER = np.iinfo(np.int64).max


def uav_rgb(uav: int) -> tuple[int, int, int]:
    """The UAV's colour (``paths.png``'s) as 8-bit RGB."""
    r, g, b = (round(255 * v) for v in to_rgb(UAV_COLOURS[uav % len(UAV_COLOURS)]))
    return r, g, b


def tint(rgb: tuple[int, int, int]) -> tuple[int, int, int]:
    """A light shade of ``rgb`` (visited cells)."""
    r, g, b = ((v + 2 * 255) // 3 for v in rgb)
    return r, g, b


def default_scale(flight: Flight) -> int:
    return int(min(16, max(2, MAX_PIXELS // max(flight.map.height, flight.map.width))))


def palette(n_uavs: int) -> np.ndarray:
    """Colours by index: free, obstacle, grid line, then each UAV's colour and its tint."""
    colours = [FREE, OBSTACLE, GRID_LINE]
    colours += [uav_rgb(i) for i in range(n_uavs)] + [tint(uav_rgb(i)) for i in range(n_uavs)]
    return np.array(colours, dtype=np.uint8)


def indexed_frames(flight: Flight, scale: int | None = None) -> tuple[list[np.ndarray], np.ndarray]:
    """The frames as ``(height * scale, width * scale)`` palette indices, and the palette."""
    scale = scale or default_scale(flight)
    layout = flight.map
    h, w = layout.height, layout.width
    n = len(layout.starts)
    positions = flight.positions()
    first = np.full((h, w), NEVER, dtype=np.int64)  # the frame a cell is first visited in
    owner = np.zeros((h, w), dtype=np.uint8)
    for k, cells in enumerate(positions):
        for i, (r, c) in enumerate(cells):
            if first[r, c] == NEVER:
                first[r, c], owner[r, c] = k, i
    base = np.where(np.array([[ch == "#" for ch in row] for row in layout.grid]), 1, 0).astype(np.uint8)
    visited = (3 + n + owner).astype(np.uint8)
    lines = np.zeros((h * scale, w * scale), dtype=bool)
    if scale >= 4:
        lines[::scale, :] = lines[:, ::scale] = True
    margin = max(scale // 4, 1) if scale >= 3 else 0
    out = []
    for k, cells in enumerate(positions):
        small = np.where(first <= k, visited, base)
        frame = np.repeat(np.repeat(small, scale, axis=0), scale, axis=1)
        frame[lines] = 2
        for i, (r, c) in enumerate(cells):
            top, left = r * scale + margin, c * scale + margin
            frame[top : top + scale - 2 * margin, left : left + scale - 2 * margin] = 3 + i
        out.append(frame)
    return out, palette(n)


def frames(flight: Flight, scale: int | None = None) -> list[np.ndarray]:
    """The frames as ``(height * scale, width * scale, 3)`` uint8 RGB arrays."""
    indices, colours = indexed_frames(flight, scale)
    return [colours[frame] for frame in indices]


def gif_bytes(flight: Flight, scale: int | None = None, frame_ms: int = 120) -> bytes:
    """The animation as GIF bytes (looping, ``frame_ms`` per frame, the last held a second).

    A cycle in which nothing changed (every UAV hovering or blocked) is merged by the GIF writer
    into the frame before it, its time added to that frame's.
    """
    from PIL import Image

    indices, colours = indexed_frames(flight, scale)
    flat = colours.flatten().tolist()
    images = []
    for frame in indices:
        image = Image.frombytes("P", (frame.shape[1], frame.shape[0]), frame.tobytes())
        image.putpalette(flat)
        images.append(image)
    durations = [frame_ms] * (len(images) - 1) + [1000]
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0)
    return buffer.getvalue()


def mp4_available() -> bool:
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def mp4_bytes(flight: Flight, scale: int | None = None, fps: int = 8) -> bytes:
    """The animation as MP4 (H.264) bytes.

    Raises:
        UavswarmError: imageio's ffmpeg writer is not installed (``pip install imageio-ffmpeg``).
    """
    if not mp4_available():
        raise UavswarmError("format mp4 needs imageio's ffmpeg writer: pip install imageio-ffmpeg")
    import imageio.v3 as iio

    scale = scale or default_scale(flight)
    images = frames(flight, scale + scale % 2)  # H.264 wants even sizes
    return iio.imwrite("<bytes>", images, extension=".mp4", fps=fps, macro_block_size=1)
