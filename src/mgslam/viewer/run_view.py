"""``mgslam view``: a finished run (or a bare PLY) in the browser, with a time slider over keyframes.

The Gaussian map is split by the first keyframe that saw each Gaussian (:mod:`.timeline`), one
splat node per keyframe, so moving the slider to keyframe k shows the map as those k keyframes
saw it, the frusta of keyframes 0..k (the k-th in red) and the trajectory up to that keyframe's
time. Checkboxes show or hide the map, the Gaussians added by structure completion (tinted
magenta), the mesh and the keyframe frusta.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mgslam.config.viewer import ViewerConfig
from mgslam.viewer.scene import (
    CURRENT_RGB,
    KEYFRAME_RGB,
    draw_frustum,
    draw_mesh,
    draw_path,
    draw_splats,
    frame_view,
)
from mgslam.viewer.scene_files import SceneFiles
from mgslam.viewer.timeline import first_seen_keyframe


@dataclass
class RunView:
    """The scene nodes of a shown run and the GUI that drives them (see the module docstring)."""

    server: object
    scene: SceneFiles
    config: ViewerConfig
    chunks: list = field(default_factory=list)  # splat node of each keyframe's Gaussians (or None)
    frusta: list = field(default_factory=list)
    completed: object = None
    mesh: object = None
    map_box: object = None  # GUI checkboxes: the map, the keyframe frusta
    frusta_box: object = None
    keyframe: int = 0

    def show_keyframe(self, k: int) -> None:
        """Shows the run as it was at keyframe ``k`` (0-based; clamped)."""
        n = len(self.scene.keyframe_timestamps_s)
        self.keyframe = k = int(np.clip(k, 0, max(n - 1, 0)))
        show_map = self.map_box is None or self.map_box.value
        show_frusta = self.frusta_box is None or self.frusta_box.value
        with self.server.atomic():
            for i, chunk in enumerate(self.chunks):
                if chunk is not None:
                    chunk.visible = show_map and i <= k
            for i, frustum in enumerate(self.frusta):
                frustum.visible = show_frusta and i <= k
                frustum.color = CURRENT_RGB if i == k else KEYFRAME_RGB
            if n and len(self.scene.world_from_cam):
                until = self.scene.keyframe_timestamps_s[k]
                shown = self.scene.world_from_cam[self.scene.timestamps_s <= until + 1e-6]
                draw_path(self.server.scene, "/trajectory", shown)


def show_run(server, scene: SceneFiles, config: ViewerConfig) -> RunView:
    """Draws ``scene`` into the viser ``server`` and adds the GUI; returns the view."""
    view = RunView(server, scene, config)
    poses = scene.keyframe_world_from_cam if len(scene.keyframe_world_from_cam) else scene.world_from_cam
    centres = scene.map_splats.centers if scene.map_splats is not None else None
    if centres is None and scene.mesh is not None:
        centres = scene.mesh.vertices
    frame_view(server, poses, centres)
    n_kf = len(scene.keyframe_timestamps_s)
    if scene.map_splats is not None:
        first = first_seen_keyframe(scene.map_splats.centers, scene.keyframe_world_from_cam, scene.camera)
        for k in range(max(n_kf, 1)):
            part = scene.map_splats.subset(first == k)
            view.chunks.append(draw_splats(server.scene, f"/map/kf_{k:05d}", part) if len(part) else None)
    if scene.completed_splats is not None:
        view.completed = draw_splats(server.scene, "/completed", scene.completed_splats.tinted())
    if scene.mesh is not None:
        alone = scene.map_splats is None
        view.mesh = draw_mesh(server.scene, "/mesh", scene.mesh, visible=alone)
    for k, pose in enumerate(scene.keyframe_world_from_cam):
        image = scene.keyframe_images[k] if k < len(scene.keyframe_images) else None
        view.frusta.append(
            draw_frustum(server.scene, f"/keyframes/{k:05d}", pose, scene.camera, image=image,
                         scale_m=config.frustum_scale_m)
        )
    if not n_kf and len(scene.world_from_cam):
        draw_path(server.scene, "/trajectory", scene.world_from_cam)
    _add_gui(view)
    view.show_keyframe(n_kf - 1)
    return view


def _add_gui(view: RunView) -> None:
    gui, scene = view.server.gui, view.scene
    lines = [f"**{scene.name}**"]
    if scene.map_splats is not None:
        lines.append(f"{len(scene.map_splats)} Gaussians")
    if scene.completed_splats is not None:
        lines.append(f"{len(scene.completed_splats)} added by structure completion (magenta)")
    if scene.mesh is not None:
        lines.append(f"mesh: {len(scene.mesh.triangles)} triangles")
    if len(scene.world_from_cam):
        lines.append(f"{len(scene.world_from_cam)} poses, {len(scene.keyframe_timestamps_s)} keyframes")
    lines += scene.notes
    gui.add_markdown("  \n".join(lines))
    n_kf = len(scene.keyframe_timestamps_s)
    if n_kf > 1:
        slider = gui.add_slider("keyframe", min=0, max=n_kf - 1, step=1, initial_value=n_kf - 1)
        slider.on_update(lambda _: view.show_keyframe(slider.value))
    refresh = lambda _: view.show_keyframe(view.keyframe)  # noqa: E731
    if view.chunks:
        view.map_box = gui.add_checkbox("Gaussian map", initial_value=True)
        view.map_box.on_update(refresh)
    if view.completed is not None:
        box = gui.add_checkbox("completed regions", initial_value=True)
        box.on_update(lambda _: setattr(view.completed, "visible", box.value))
    if view.mesh is not None:
        mesh_box = gui.add_checkbox("mesh", initial_value=view.mesh.visible)
        mesh_box.on_update(lambda _: setattr(view.mesh, "visible", mesh_box.value))
    if view.frusta:
        view.frusta_box = gui.add_checkbox("keyframes", initial_value=True)
        view.frusta_box.on_update(refresh)
