"""Procedural albedo textures: wood planks, tiles, brick, carpet, paint, posters, rugs, books.

Every generator takes a ``numpy.random.Generator`` and the texture side in pixels and returns a
:class:`Material`. Tiled textures are periodic (built from FFT-filtered noise and layouts that wrap),
so they repeat without seams; single images (posters, rugs, book rows) map 0..1 across one face.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import scipy.fft


@dataclass(frozen=True)
class Material:
    """An albedo image and how it maps onto faces.

    Attributes:
        name: short description ("wood floor", "poster 2", ...).
        image: S×S×3 uint8 RGB albedo.
        tile_m: metres one image covers along (u, v) for tiled materials; ``None`` for images that
            span each face once (0..1 texture coordinates).
        textured: False for plain surfaces (paint), where point features fail.
    """

    name: str
    image: np.ndarray
    tile_m: tuple[float, float] | None
    textured: bool


def periodic_noise(rng: np.random.Generator, size: int, sigma_px: tuple[float, float] | float) -> np.ndarray:
    """Seamlessly tiling Gaussian-filtered white noise, S×S float32, zero mean, unit std.

    Args:
        sigma_px: blur sigma in pixels, one value or ``(along u, along v)`` for streaks.
    """
    su, sv = (sigma_px, sigma_px) if np.isscalar(sigma_px) else sigma_px
    spectrum = scipy.fft.rfft2(rng.standard_normal((size, size), dtype=np.float32), workers=-1)
    fv = np.fft.fftfreq(size)[:, None].astype(np.float32)
    fu = np.fft.rfftfreq(size)[None, :].astype(np.float32)
    spectrum *= np.exp(np.float32(-2.0 * np.pi**2) * ((su * fu) ** 2 + (sv * fv) ** 2))
    field = scipy.fft.irfft2(spectrum, s=(size, size), workers=-1)
    field -= field.mean()
    return (field / max(field.std(), 1e-12)).astype(np.float32)


def _to_image(rgb: np.ndarray) -> np.ndarray:
    return np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8)


def _jitter_colour(rng: np.random.Generator, colour: np.ndarray, amount: float) -> np.ndarray:
    return np.clip(colour * (1.0 + amount * rng.uniform(-1, 1)) + 0.03 * amount * rng.uniform(-1, 1, 3), 0, 1)


def _grid_cells(size: int, n_u: int, n_v: int, offsets_u: np.ndarray | None = None) -> tuple:
    """Cell index and position inside the cell for a grid of n_u × n_v cells that wraps.

    ``offsets_u`` shifts each row along u by a fraction of a cell (running bond, staggered planks).
    Returns (cell_u, cell_v, frac_u, frac_v) as S×S arrays (cell ids are per row for cell_u).
    """
    coord = (np.arange(size) + 0.5) / size
    v = coord[:, None] * n_v
    cell_v = np.floor(v).astype(np.int64)
    frac_v = v - cell_v
    shift = 0.0 if offsets_u is None else offsets_u[cell_v % n_v]
    u = (coord[None, :] * n_u + shift) % n_u
    cell_u = np.floor(u).astype(np.int64)
    frac_u = u - cell_u
    return np.broadcast_to(cell_u, (size, size)), np.broadcast_to(cell_v, (size, size)), frac_u, frac_v


def plain(rng: np.random.Generator, size: int, colour: tuple[float, float, float], name: str) -> Material:
    """Flat paint: one colour with a barely visible low-frequency variation (no point features)."""
    small = 64
    shade = cv2.resize(periodic_noise(rng, small, 12.0), (size, size), interpolation=cv2.INTER_LINEAR)
    rgb = np.asarray(colour, np.float32) * (1.0 + 0.006 * shade[..., None])
    return Material(name, _to_image(rgb), (4.0, 4.0), textured=False)


def wood_floor(rng: np.random.Generator, size: int, tone: np.ndarray | None = None) -> Material:
    """Staggered planks (0.2 m × 1.2 m in a 2.4 m tile) with grain and dark joints."""
    tone = (
        rng.choice(np.array([[0.62, 0.44, 0.28], [0.50, 0.33, 0.20], [0.74, 0.60, 0.44]]))
        if tone is None
        else tone
    )
    rows, per_row = 12, 2
    offsets = rng.uniform(0, 1, rows)
    cell_u, cell_v, frac_u, frac_v = _grid_cells(size, per_row, rows, offsets)
    plank_id = cell_v * per_row + cell_u
    plank_colours = np.stack([_jitter_colour(rng, tone, 0.14) for _ in range(rows * per_row)])
    rgb = plank_colours[plank_id]
    grain = (
        periodic_noise(rng, size, (size / 12, 1.2)) * 0.06
        + periodic_noise(rng, size, (size / 40, 0.6)) * 0.04
    )
    knots = np.clip(periodic_noise(rng, size, 6.0) - 2.6, 0, None) * 0.25
    rgb = rgb * (1.0 + grain - knots)[..., None]
    joint_u, joint_v = 2.0 / (size / per_row), 1.5 / (size / rows)
    joint = (np.minimum(frac_u, 1 - frac_u) < joint_u) | (np.minimum(frac_v, 1 - frac_v) < joint_v)
    rgb[joint] *= 0.45
    return Material("wood floor", _to_image(rgb), (2.4, 2.4), textured=True)


def tiles(
    rng: np.random.Generator,
    size: int,
    colour: np.ndarray | None = None,
    tile_m: float = 0.3,
    grout_contrast: float | None = None,
) -> Material:
    """Square ceramic tiles with grout lines, per-tile shade and faint marbling.

    ``grout_contrast``: grout this fraction darker than the tile colour (faint tiles), instead of
    the default grey grout.
    """
    palette = np.array([[0.86, 0.85, 0.80], [0.70, 0.72, 0.74], [0.72, 0.45, 0.32], [0.55, 0.62, 0.66]])
    colour = rng.choice(palette) if colour is None else colour
    n = 4
    cell_u, cell_v, frac_u, frac_v = _grid_cells(size, n, n)
    shades = np.stack([_jitter_colour(rng, colour, 0.06) for _ in range(n * n)])
    rgb = shades[cell_v * n + cell_u]
    marble = np.abs(np.sin(6.0 * periodic_noise(rng, size, size / 24) + periodic_noise(rng, size, 3.0)))
    rgb = rgb * (1.0 - 0.08 * (1.0 - marble))[..., None]
    grout = 2.5 / (size / n)
    line = (np.minimum(frac_u, 1 - frac_u) < grout) | (np.minimum(frac_v, 1 - frac_v) < grout)
    grout_shade = 0.9 + 0.2 * rng.uniform()
    if grout_contrast is None:
        rgb[line] = np.array([0.55, 0.54, 0.52]) * grout_shade
    else:
        rgb[line] = colour * (1.0 - grout_contrast)
    return Material("tiles", _to_image(rgb), (n * tile_m, n * tile_m), textured=True)


def brick(rng: np.random.Generator, size: int) -> Material:
    """Running-bond brick (0.215 × 0.065 m bricks, 10 mm mortar): 4 bricks × 8 courses per tile."""
    per_row, courses = 4, 8
    offsets = np.where(np.arange(courses) % 2 == 1, 0.5, 0.0)
    cell_u, cell_v, frac_u, frac_v = _grid_cells(size, per_row, courses, offsets)
    base = rng.choice(np.array([[0.60, 0.28, 0.20], [0.66, 0.40, 0.30], [0.52, 0.30, 0.26]]))
    colours = np.stack([_jitter_colour(rng, base, 0.18) for _ in range(per_row * courses)])
    rgb = colours[cell_v * per_row + cell_u]
    rgb = (
        rgb
        * (1.0 + 0.07 * periodic_noise(rng, size, 1.5) + 0.05 * periodic_noise(rng, size, 10.0))[..., None]
    )
    mortar_u, mortar_v = 0.5 * 0.010 / 0.225, 0.5 * 0.010 / 0.075
    mortar = (np.minimum(frac_u, 1 - frac_u) < mortar_u) | (np.minimum(frac_v, 1 - frac_v) < mortar_v)
    rgb[mortar] = (
        np.array([0.74, 0.72, 0.68]) * (1.0 + 0.05 * periodic_noise(rng, size, 1.0)[mortar])[:, None]
    )
    return Material("brick", _to_image(rgb), (0.9, 0.6), textured=True)


def carpet(rng: np.random.Generator, size: int) -> Material:
    """Fine-grained carpet pile in one colour."""
    colour = rng.choice(np.array([[0.45, 0.47, 0.52], [0.58, 0.50, 0.40], [0.35, 0.42, 0.36]]))
    pile = 0.10 * periodic_noise(rng, size, 0.8) + 0.05 * periodic_noise(rng, size, 8.0)
    return Material("carpet", _to_image(colour * (1.0 + pile)[..., None]), (0.8, 0.8), textured=True)


def ceiling_panels(rng: np.random.Generator, size: int) -> Material:
    """Suspended-ceiling panels (0.6 m grid) with a speckled surface and grey rails."""
    n = 2
    _, _, frac_u, frac_v = _grid_cells(size, n, n)
    speckle = 0.05 * periodic_noise(rng, size, 1.0) + 0.02 * periodic_noise(rng, size, 20.0)
    rgb = np.array([0.90, 0.90, 0.88]) * (1.0 + speckle)[..., None]
    rail = 4.0 / (size / n)
    line = (np.minimum(frac_u, 1 - frac_u) < rail) | (np.minimum(frac_v, 1 - frac_v) < rail)
    rgb[line] = [0.62, 0.62, 0.62]
    return Material("ceiling panels", _to_image(rgb), (1.2, 1.2), textured=True)


def wood_laminate(rng: np.random.Generator, size: int) -> Material:
    """Furniture wood: long grain streaks in a light or dark tone."""
    tone = rng.choice(np.array([[0.70, 0.55, 0.38], [0.42, 0.28, 0.18], [0.82, 0.74, 0.62]]))
    grain = (
        periodic_noise(rng, size, (size / 8, 1.0)) * 0.07 + periodic_noise(rng, size, (size / 30, 3.0)) * 0.05
    )
    return Material("wood", _to_image(tone * (1.0 + grain)[..., None]), (1.0, 1.0), textured=True)


def fabric(rng: np.random.Generator, size: int) -> Material:
    """Upholstery: a woven check of two close tones."""
    colour = rng.choice(
        np.array([[0.30, 0.38, 0.55], [0.55, 0.25, 0.22], [0.40, 0.45, 0.35], [0.6, 0.6, 0.58]])
    )
    x = np.arange(size)
    weave = ((x[:, None] // 3 + x[None, :] // 3) % 2).astype(np.float32)
    rgb = colour * (0.94 + 0.08 * weave + 0.05 * periodic_noise(rng, size, 2.0))[..., None]
    return Material("fabric", _to_image(rgb), (0.3, 0.3), textured=True)


def rug(rng: np.random.Generator, size: int) -> Material:
    """A patterned rug: borders and a diamond field, woven texture (maps once onto its quad)."""
    palettes = np.array(
        [
            [[0.55, 0.16, 0.14], [0.80, 0.68, 0.50], [0.20, 0.22, 0.35], [0.85, 0.80, 0.70]],
            [[0.20, 0.27, 0.40], [0.70, 0.62, 0.48], [0.45, 0.15, 0.15], [0.85, 0.82, 0.74]],
            [[0.78, 0.72, 0.60], [0.45, 0.50, 0.42], [0.30, 0.25, 0.20], [0.60, 0.30, 0.20]],
            [[0.35, 0.35, 0.38], [0.75, 0.75, 0.72], [0.15, 0.15, 0.18], [0.62, 0.52, 0.30]],
        ]
    )
    palette = palettes[rng.integers(len(palettes))] * rng.uniform(0.9, 1.1)
    coord = (np.arange(size) + 0.5) / size
    u, v = np.meshgrid(coord, coord)
    edge = np.minimum(np.minimum(u, 1 - u), np.minimum(v, 1 - v))
    n_motifs = int(rng.integers(4, 9))
    diamond = (np.abs(((u * n_motifs) % 1) - 0.5) + np.abs(((v * n_motifs) % 1) - 0.5)) < 0.3
    rgb = np.where(diamond[..., None], palette[1], palette[0])
    rgb = np.where((edge < 0.12)[..., None], palette[2], rgb)
    rgb = np.where(((edge > 0.05) & (edge < 0.07))[..., None], palette[3], rgb)
    rgb = rgb * (1.0 + 0.08 * periodic_noise(rng, size, 0.8))[..., None]
    return Material("rug", _to_image(rgb), None, textured=True)


def poster(rng: np.random.Generator, size: int, index: int) -> Material:
    """A framed poster: coloured background, shapes and a line of text."""
    top, bottom = rng.uniform(0.1, 0.95, (2, 3))
    ramp = np.linspace(0, 1, size, dtype=np.float32)[:, None, None]
    canvas = _to_image(((1 - ramp) * top + ramp * bottom) * np.ones((size, size, 3), np.float32))

    def colour() -> tuple[int, ...]:
        return tuple(int(c) for c in rng.integers(0, 256, 3))

    for _ in range(int(rng.integers(4, 9))):
        centre = tuple(int(c) for c in rng.integers(size // 8, size * 7 // 8, 2))
        if rng.uniform() < 0.5:
            cv2.circle(canvas, centre, int(rng.integers(size // 16, size // 4)), colour(), -1, cv2.LINE_AA)
        else:
            half = rng.integers(size // 16, size // 4, 2)
            p0 = (centre[0] - int(half[0]), centre[1] - int(half[1]))
            cv2.rectangle(canvas, p0, (centre[0] + int(half[0]), centre[1] + int(half[1])), colour(), -1)
    letters = "".join(chr(int(c)) for c in rng.integers(65, 91, int(rng.integers(5, 9))))
    cv2.putText(
        canvas,
        letters,
        (size // 10, size * 9 // 10),
        cv2.FONT_HERSHEY_DUPLEX,
        size / 260.0,
        (15, 15, 15),
        max(1, size // 120),
        cv2.LINE_AA,
    )
    border, frame = size // 24, max(2, size // 100)
    for width, value in ((border, 242), (frame, 25)):
        canvas[:width], canvas[-width:], canvas[:, :width], canvas[:, -width:] = value, value, value, value
    return Material(f"poster {index}", canvas, None, textured=True)


def books(rng: np.random.Generator, size: int) -> Material:
    """A row of book spines of random width, height and colour in front of a dark shelf back."""
    canvas = np.full((size, size, 3), 0.12, np.float32)
    x = 0
    while x < size:
        width = int(rng.integers(size // 40, size // 14))
        top = int(rng.integers(0, size // 4))
        colour = rng.uniform(0.1, 0.85, 3)
        canvas[top:, x : x + width - 1] = colour
        band = int(rng.integers(top + size // 10, size - size // 6))
        canvas[band : band + size // 30, x + 1 : x + width - 2] = 0.9 - 0.8 * colour
        x += width
    canvas *= 1.0 + 0.04 * periodic_noise(rng, size, 1.5)[..., None]
    return Material("books", _to_image(canvas), None, textured=True)


def screen(rng: np.random.Generator, size: int) -> Material:
    """A switched-off screen: dark glossy gradient with a thin bezel."""
    ramp = np.linspace(0.05, 0.16, size, dtype=np.float32)
    canvas = np.broadcast_to((ramp[:, None] + ramp[None, :])[..., None] * 0.5, (size, size, 3)).copy()
    bezel = size // 30
    canvas[:bezel], canvas[-bezel:], canvas[:, :bezel], canvas[:, -bezel:] = 0.03, 0.03, 0.03, 0.03
    return Material("screen", _to_image(canvas * (1 + 0.02 * rng.uniform())), None, textured=False)


def cardboard(rng: np.random.Generator, size: int) -> Material:
    """Brown corrugated board with fibres and smudges."""
    colour = np.array([0.66, 0.50, 0.33]) * rng.uniform(0.9, 1.1)
    fibres = 0.05 * periodic_noise(rng, size, (3.0, 0.7)) + 0.06 * periodic_noise(rng, size, 25.0)
    return Material("cardboard", _to_image(colour * (1.0 + fibres)[..., None]), (0.6, 0.6), textured=True)
