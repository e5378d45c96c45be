"""Drawing mgslam's objects into a viser scene: Gaussian splats, camera paths, frusta, meshes, and
framing the view (up direction and first camera) from the trajectory. Shared by the run viewer
and the live viewer; ``scene`` arguments are a ``viser.SceneApi`` (``server.scene``)."""

from __future__ import annotations

import math

import numpy as np

from mgslam.geometry.se3 import matrix_to_quat_xyzw
from mgslam.io.ply_mesh import TriangleMeshArrays
from mgslam.types import Camera
from mgslam.viewer.splats import Splats

#: Vertical field of view of frusta whose camera is unknown, radians (and their aspect ratio).
DEFAULT_FOV_Y_RAD = math.radians(45.0)
DEFAULT_ASPECT = 4.0 / 3.0
#: Colours (RGB 0..255): keyframe frusta, the current camera, the trajectory.
KEYFRAME_RGB = (40, 110, 230)
CURRENT_RGB = (235, 60, 30)
TRAJECTORY_RGB = (230, 150, 20)


def wxyz_position(world_from_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """viser's ``(wxyz, position)`` of a 4×4 camera-to-world pose (viser frusta use OpenCV axes)."""
    xyzw = matrix_to_quat_xyzw(np.asarray(world_from_cam, np.float64)[:3, :3])
    return np.array([xyzw[3], xyzw[0], xyzw[1], xyzw[2]]), np.asarray(world_from_cam, np.float64)[:3, 3]


def up_direction(world_from_cam: np.ndarray) -> np.ndarray:
    """Unit world 'up' guessed from N×4×4 camera poses: minus the mean camera y axis (OpenCV y
    points down in the image, and hand-held or robot cameras are held roughly upright); +z when
    there is no pose."""
    poses = np.asarray(world_from_cam, np.float64).reshape(-1, 4, 4)
    up = -poses[:, :3, 1].sum(axis=0)
    norm = np.linalg.norm(up)
    return up / norm if norm > 1e-9 else np.array([0.0, 0.0, 1.0])


def frame_view(server, world_from_cam: np.ndarray, points_in_world: np.ndarray | None) -> None:
    """Sets the scene's up direction and the first view: from above and behind the first camera,
    looking at the middle of the map (or of the trajectory)."""
    poses = np.asarray(world_from_cam, np.float64).reshape(-1, 4, 4)
    up = up_direction(poses)
    server.scene.set_up_direction(tuple(up))
    if points_in_world is not None and len(points_in_world):
        target = np.median(points_in_world, axis=0)
        extent = float(np.percentile(np.linalg.norm(points_in_world - target, axis=1), 90))
    elif len(poses):
        target = poses[:, :3, 3].mean(axis=0)
        extent = float(np.linalg.norm(poses[:, :3, 3] - target, axis=1).max())
    else:
        return
    extent = max(extent, 0.5)
    back = -poses[0, :3, 2] if len(poses) else np.array([1.0, 0.0, 0.0])
    back -= up * float(back @ up)
    back = back / np.linalg.norm(back) if np.linalg.norm(back) > 1e-9 else np.array([1.0, 0.0, 0.0])
    server.initial_camera.look_at = tuple(target)
    server.initial_camera.position = tuple(target + 1.6 * extent * back + 1.2 * extent * up)
    server.initial_camera.up = tuple(up)


def draw_splats(scene, name: str, splats: Splats, *, visible: bool = True):
    """Adds (or replaces) the Gaussian splat node ``name``."""
    return scene.add_gaussian_splats(
        name,
        centers=splats.centers,
        covariances=splats.covariances,
        rgbs=splats.rgbs,
        opacities=splats.opacities,
        visible=visible,
    )


def draw_path(scene, name: str, world_from_cam: np.ndarray, rgb=TRAJECTORY_RGB, thickness_px: float = 2.5):
    """The camera centres joined in order (line segments, screen-space width); None for < 2 poses."""
    centres = np.asarray(world_from_cam, np.float64).reshape(-1, 4, 4)[:, :3, 3]
    if len(centres) < 2:
        return None
    segments = np.stack([centres[:-1], centres[1:]], axis=1).astype(np.float32)
    return scene.add_line_segments(
        name, points=segments, colors=rgb, thickness=thickness_px, thickness_units="screen"
    )


def draw_frustum(
    scene,
    name: str,
    world_from_cam: np.ndarray,
    camera: Camera | None,
    *,
    image: np.ndarray | None = None,
    rgb=KEYFRAME_RGB,
    scale_m: float = 0.12,
    visible: bool = True,
):
    """A camera frustum at ``world_from_cam`` shaped by ``camera`` (a 45° 4:3 one when None), with
    ``image`` (H×W×3 uint8) on its far plane."""
    if camera is None:
        fov_y, aspect = DEFAULT_FOV_Y_RAD, DEFAULT_ASPECT
    else:
        fov_y, aspect = 2.0 * math.atan2(camera.height / 2.0, camera.fy), camera.width / camera.height
    wxyz, position = wxyz_position(world_from_cam)
    return scene.add_camera_frustum(
        name,
        fov=fov_y,
        aspect=aspect,
        scale=scale_m,
        thickness=2.0,
        thickness_units="screen",
        color=rgb,
        image=image,
        format="jpeg",
        wxyz=wxyz,
        position=position,
        visible=visible,
    )


def draw_mesh(scene, name: str, mesh: TriangleMeshArrays, *, visible: bool = True):
    """The triangle mesh with its vertex colours."""
    import trimesh

    shape = trimesh.Trimesh(
        vertices=mesh.vertices, faces=mesh.triangles, vertex_colors=mesh.colors, process=False
    )
    return scene.add_mesh_trimesh(name, shape, visible=visible)
