"""Mesh extraction from flat Gaussians: level-set points, screened Poisson, trimming, colours.

For an opaque flat Gaussian the level set ``nu(p) = LEVEL`` of its density is the ellipse of radii
``sqrt(-2 log LEVEL)`` times its two in-plane scales (SuGaR's nu^*); points are drawn uniformly on
these ellipses, as many per Gaussian as its share of the total area, each with the Gaussian's
colour and its normal oriented towards the nearest view camera. Open3D's screened Poisson
reconstruction turns them into a watertight surface, which is then trimmed: vertices of low
Poisson density (the bottom ``density_trim_quantile``), vertices farther than ``support_radius_m``
from every sample, and vertices outside the structure boundary (plus a margin) are removed.
Vertex colours are those of the nearest sample. With a floor reference, the floor vertices of the
trimmed mesh are finally moved onto the floor plane as the samples were
(:func:`~mgslam.mesh.floor.planarise_floor`): Poisson's own smoothing leaves bumps where samples
that were not moved (tilted more than the limit) meet the floor.
"""

from __future__ import annotations

import logging
import math

import numpy as np
import open3d as o3d
import torch
from scipy.spatial import cKDTree

from mgslam.config.mesh import MeshConfig
from mgslam.io.ply_mesh import TriangleMeshArrays
from mgslam.io.structure_file import StructureCalibration
from mgslam.mesh.flat import FlatGaussians
from mgslam.mesh.floor import FloorReference, planarise_floor

logger = logging.getLogger(__name__)

#: Density level of the extracted level set (SuGaR samples the 0.5 level).
LEVEL = 0.5


def level_set_points(
    flat: FlatGaussians, n_points: int, camera_centres: np.ndarray, generator: torch.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on the flat Gaussians' level set.

    Args:
        flat: the flat Gaussians.
        n_points: total number of samples, drawn from the Gaussians in proportion to their area.
        camera_centres: V×3 view centres; each normal is oriented towards the nearest one.

    Returns:
        ``(points N×3, normals N×3, colours N×3 in [0, 1], rows N)``: float64 world coordinates and
        the row in ``flat`` of each point's Gaussian.
    """
    with torch.no_grad():
        scales = torch.exp(flat.log_scales()).double()
        rot = flat.rotations().double()
        mask = flat.flat_mask()
        in_plane = scales[~mask].view(-1, 2)
        radius = math.sqrt(-2.0 * math.log(LEVEL))
        area = math.pi * radius**2 * in_plane[:, 0] * in_plane[:, 1]
        index = torch.multinomial(area / area.sum(), n_points, replacement=True, generator=generator)
        r = torch.sqrt(torch.rand(len(index), generator=generator, dtype=torch.float64)) * radius
        theta = torch.rand(len(index), generator=generator, dtype=torch.float64) * (2 * math.pi)
        local = torch.zeros(len(index), 3, dtype=torch.float64)
        axes = torch.nonzero(~mask[index])[:, 1].view(-1, 2)
        rows = torch.arange(len(index))
        local[rows, axes[:, 0]] = r * torch.cos(theta) * scales[index, axes[:, 0]]
        local[rows, axes[:, 1]] = r * torch.sin(theta) * scales[index, axes[:, 1]]
        means = flat.means.detach().double()[index]
        points = means + (rot[index] @ local[:, :, None])[..., 0]
        normals = flat.normals().detach().double()[index]
        colours = flat.colors.detach().double().clamp(0, 1)[index]
    points, normals = points.numpy(), normals.numpy()
    nearest = cKDTree(camera_centres).query(points)[1]
    flip = ((camera_centres[nearest] - points) * normals).sum(axis=1) < 0
    normals[flip] *= -1
    return points, normals, colours.numpy(), index.numpy()


def inside_boundary(points: np.ndarray, structure: StructureCalibration, margin_m: float) -> np.ndarray:
    """N bool: world points inside the structure boundary (Manhattan frame box) grown by ``margin_m``."""
    if structure.boundary_min_m is None or structure.boundary_max_m is None:
        return np.ones(len(points), bool)
    in_manhattan = points @ np.asarray(structure.R_world_from_manhattan)
    lo, hi = structure.boundary_min_m - margin_m, structure.boundary_max_m + margin_m
    return np.all((in_manhattan >= lo) & (in_manhattan <= hi), axis=1)


def mesh_to_arrays(mesh: o3d.geometry.TriangleMesh) -> TriangleMeshArrays:
    """A legacy Open3D mesh with vertex colours (0..1) and normals as :class:`TriangleMeshArrays`."""
    if not mesh.has_vertex_normals():
        mesh.compute_vertex_normals()
    vertices = np.asarray(mesh.vertices, np.float32)
    colours = np.asarray(mesh.vertex_colors) if mesh.has_vertex_colors() else np.full((len(vertices), 3), 0.5)
    return TriangleMeshArrays(
        vertices=vertices,
        triangles=np.asarray(mesh.triangles, np.int32).reshape(-1, 3),
        normals=np.asarray(mesh.vertex_normals, np.float32).reshape(-1, 3),
        colors=np.clip(np.round(colours * 255), 0, 255).astype(np.uint8).reshape(-1, 3),
    )


def poisson_surface(
    points: np.ndarray, normals: np.ndarray, colours: np.ndarray, config: MeshConfig
) -> tuple[o3d.geometry.TriangleMesh, np.ndarray]:
    """Screened Poisson surface of N oriented points (world, metres) and its per-vertex density.

    It runs on every core whatever ``config.threads`` says: on the 2-core machine under load 25-30,
    100k points at depth 8 took 52-59 s on two threads and 75-82 s on one, for the same 7.5 s of CPU.
    """
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.normals = o3d.utility.Vector3dVector(normals)
    cloud.colors = o3d.utility.Vector3dVector(colours)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
        mesh, densities = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
            cloud,
            depth=config.poisson_depth,
            samples_per_node=config.poisson_samples_per_node,
            point_weight=config.poisson_point_weight,
            n_threads=-1,  # all cores: its coarse threads do not suffer from load as torch's do
        )
    return mesh, np.asarray(densities)


def trim_mesh(
    mesh: o3d.geometry.TriangleMesh,
    densities: np.ndarray,
    points: np.ndarray,
    colours: np.ndarray,
    config: MeshConfig,
    structure: StructureCalibration | None,
    observed: np.ndarray | None = None,
) -> o3d.geometry.TriangleMesh:
    """The Poisson surface trimmed and coloured from its samples (see the module docstring), in place.

    ``observed`` (N bool, default all) marks the samples of mapped Gaussians, as opposed to those
    structure completion added: a vertex outside the structure boundary stays when it lies within
    ``support_radius_m`` of an observed sample (the boundary, from line endpoints, can miss a part
    of the scene the camera saw, such as a room through a door).
    """
    vertices = np.asarray(mesh.vertices)
    remove = densities < np.quantile(densities, config.density_trim_quantile)
    tree = cKDTree(points)
    distance = tree.query(vertices, distance_upper_bound=config.support_radius_m)[0]
    remove |= ~np.isfinite(distance)
    if structure is not None:
        outside = np.flatnonzero(~inside_boundary(vertices, structure, config.boundary_margin_m))
        observed_points = points if observed is None else points[observed]
        if len(outside) and len(observed_points):
            near = cKDTree(observed_points).query(
                vertices[outside], distance_upper_bound=config.support_radius_m
            )[0]
            outside = outside[~np.isfinite(near)]
        remove[outside] = True
    mesh.remove_vertices_by_mask(remove)
    mesh.remove_unreferenced_vertices()
    nearest = tree.query(np.asarray(mesh.vertices))[1]
    mesh.vertex_colors = o3d.utility.Vector3dVector(colours[nearest])
    mesh.compute_vertex_normals()
    logger.info(
        "Poisson: %d points -> %d vertices, %d triangles after trimming (%d vertices removed)",
        len(points),
        len(mesh.vertices),
        len(mesh.triangles),
        int(remove.sum()),
    )
    return mesh


def planarise_mesh_floor(
    mesh: o3d.geometry.TriangleMesh, floor: FloorReference, band_m: float, max_tilt_deg: float
) -> int:
    """Moves the mesh's floor vertices onto the floor plane and recomputes the normals, in place.

    A vertex is floor by :func:`~mgslam.mesh.floor.planarise_floor`'s test on its vertex normal.
    Returns the number of vertices moved.
    """
    mesh.compute_vertex_normals()
    vertices, normals = np.asarray(mesh.vertices).copy(), np.asarray(mesh.vertex_normals).copy()
    moved = planarise_floor(vertices, normals, floor, band_m, max_tilt_deg)
    mesh.vertices = o3d.utility.Vector3dVector(vertices)
    mesh.compute_vertex_normals()
    return int(moved.sum())
