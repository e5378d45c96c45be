"""Texture sampling, level of detail and baked lighting against closed forms."""

from __future__ import annotations

import numpy as np
import open3d as o3d

from mgslam.datasets.synthetic.atlas import TextureAtlas
from mgslam.datasets.synthetic.geometry import MeshBuilder
from mgslam.datasets.synthetic.lighting import FILL_DIRECTION, LightingStyle, Lightmap
from mgslam.datasets.synthetic.textures import Material, periodic_noise
from mgslam.ops.shading import (
    ShadingTables,
    level_of_detail_reference,
    sample_albedo_reference,
    sample_irradiance_reference,
    unpack_lanes,
)


def _tables(atlas: TextureAtlas, n_faces: int = 2) -> ShadingTables:
    """Shading tables around an atlas (the face and lightmap parts unused)."""
    return ShadingTables(
        np.zeros((n_faces, 6)), np.zeros(n_faces), atlas.texels, atlas.level_start, atlas.level_side,
        atlas.level_scale, atlas.last_level, np.ones(4), np.zeros(n_faces // 2), np.full(n_faces // 2, 2),
        np.full(n_faces // 2, 2),
    )  # fmt: skip


def _albedo(tables, material, texel, lod):
    blend = sample_albedo_reference(tables, material, texel[:, 0], texel[:, 1], lod)
    return unpack_lanes(blend) / 256.0


def test_atlas_returns_texels_at_their_centres_and_box_averages_at_coarser_levels(rng):
    image = rng.integers(0, 256, (16, 16, 3)).astype(np.uint8)
    atlas = TextureAtlas(
        [
            Material("a", np.zeros((8, 8, 3), np.uint8), (1.0, 1.0), True),
            Material("b", image, (2.0, 2.0), True),
        ]
    )
    tables = _tables(atlas)
    ys, xs = np.mgrid[0:16, 0:16]
    texel = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5], axis=1).astype(np.float32)
    material = np.ones(256, np.int32)
    rgb = _albedo(tables, material, texel, np.zeros(256, np.float32))
    np.testing.assert_allclose(rgb, image.reshape(-1, 3), atol=0.01)
    # Level 1 at the centre of a 2x2 block is the block's mean (rounded to 8 bits).
    centres = np.array([[1.0, 1.0], [5.0, 9.0]], np.float32)
    level1 = _albedo(tables, np.ones(2, np.int32), centres, np.ones(2, np.float32))
    blocks = [image[0:2, 0:2].reshape(-1, 3).mean(0), image[8:10, 4:6].reshape(-1, 3).mean(0)]
    np.testing.assert_allclose(level1, blocks, atol=0.51)
    # Coordinates wrap around: one tile further is the same colour.
    shifted = _albedo(tables, material, texel + 16.0, np.zeros(256, np.float32))
    np.testing.assert_allclose(shifted, rgb, atol=1e-6)
    np.testing.assert_allclose(atlas.texel_scale(np.array([1])), [[8.0, 8.0]])


def test_level_of_detail_is_log2_of_the_texel_step_per_pixel():
    ys, xs = np.mgrid[0:20, 0:30].astype(np.float32)
    for texels_per_pixel, level in ((1.0, 0.0), (4.0, 2.0), (0.25, 0.0)):
        lod = level_of_detail_reference(
            xs * texels_per_pixel, ys * texels_per_pixel, np.zeros((20, 30), np.int64)
        )
        np.testing.assert_allclose(lod, level, atol=1e-5)
    # Steps across a surface boundary are ignored: the left and right halves keep their own level.
    scale = np.where(xs < 15, 1.0, 8.0).astype(np.float32)
    lod = level_of_detail_reference(xs * scale, ys * scale, (xs >= 15).astype(np.int64))
    np.testing.assert_allclose(lod[:, :15], 0.0, atol=1e-5)
    np.testing.assert_allclose(lod[:, 15:], 3.0, atol=1e-5)


def test_periodic_noise_tiles_without_a_seam(rng):
    field = periodic_noise(rng, 128, 6.0)
    assert abs(field.mean()) < 1e-5 and abs(field.std() - 1) < 1e-4
    inner = np.abs(np.diff(field, axis=1)).mean()
    seam = np.abs(field[:, 0] - field[:, -1]).mean()
    assert seam < 1.5 * inner


def test_baked_irradiance_matches_the_lambert_formula():
    builder = MeshBuilder()
    builder.add_rect("z", 1, 0.0, (0.0, 0.0), (2.0, 2.0), 1, 0, 0)  # a floor quad, normal +z
    builder.add_rect("x", -1, 1.0, (0.4, 0.0), (0.6, 0.5), 3, 0, 0)  # a small wall that shadows part of it
    mesh = builder.build()
    lights = np.array([[[0.0, 1.0, 2.0], [2.0, 1.0, 2.0]]])
    raycaster = o3d.t.geometry.RaycastingScene()
    raycaster.add_triangles(
        o3d.core.Tensor(mesh.vertices_m.astype(np.float32)), o3d.core.Tensor(mesh.triangles.astype(np.uint32))
    )
    lightmap = Lightmap(mesh, lights, raycaster, cell_m=0.05)
    tables = ShadingTables(
        np.zeros((4, 6)), np.zeros(4), np.zeros(1), np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)),
        np.zeros(1), lightmap.irradiance, lightmap.offset, lightmap.n_a, lightmap.n_b,
    )  # fmt: skip

    def irradiance_at(ab: np.ndarray) -> np.ndarray:
        """Irradiance at quad-0 coordinates (a, b) with a >= b (triangle 0: w1 = a - b, w2 = b)."""
        bary = np.stack([ab[:, 0] - ab[:, 1], ab[:, 1]], axis=1).astype(np.float32)
        return sample_irradiance_reference(tables, np.zeros(len(ab), np.int32), bary)

    style = LightingStyle()
    points = np.array([[1.7, 0.3, 0.0], [1.5, 0.5, 0.0]])
    got = irradiance_at(points[:, :2] / 2.0)
    expected = []
    for p in points:
        value = style.ambient + style.fill * (0.5 + 0.5 * FILL_DIRECTION[2])
        for light in lights[0]:
            d = light - p
            value += (
                style.power * (d[2] / np.linalg.norm(d)) / (1 + (np.linalg.norm(d) / style.falloff_m) ** 2)
            )
        expected.append(value)
    np.testing.assert_allclose(got, expected, rtol=0.02)
    # Behind the small wall (x just above 1, y between its ends) the light at x = 0 is hidden.
    shadowed = irradiance_at(np.array([[0.55, 0.25]]))[0]
    d = lights[0, 1] - np.array([1.1, 0.5, 0.0])  # a grid node; its ray to x = 0 crosses the wall
    only_right = (
        style.ambient
        + style.fill * (0.5 + 0.5 * FILL_DIRECTION[2])
        + style.power * (d[2] / np.linalg.norm(d)) / (1 + (np.linalg.norm(d) / style.falloff_m) ** 2)
    )
    np.testing.assert_allclose(shadowed, only_right, rtol=0.03)
