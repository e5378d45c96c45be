"""mgslam view's scene in a real viser server: nodes per keyframe, the time slider, the toggles."""

import numpy as np
import pytest

from mgslam.config.viewer import ViewerConfig
from mgslam.viewer.run_view import show_run
from mgslam.viewer.scene import CURRENT_RGB, KEYFRAME_RGB, up_direction, wxyz_position
from mgslam.viewer.scene_files import load_scene
from mgslam.viewer.timeline import first_seen_keyframe

pytest.importorskip("viser")


@pytest.fixture
def server():
    from mgslam.viewer.server import start_server

    server = start_server(ViewerConfig(port=0), "test")
    yield server
    server.stop()


def test_slider_shows_the_run_up_to_a_keyframe(server, tiny_run):
    run, data = tiny_run
    scene = load_scene(run, data=data)
    view = show_run(server, scene, ViewerConfig())
    first = first_seen_keyframe(scene.map_splats.centers, scene.keyframe_world_from_cam, scene.camera)
    assert len(view.chunks) == 4 and len(view.frusta) == 4
    assert [c is not None for c in view.chunks] == [bool((first == k).any()) for k in range(4)]
    assert view.completed is not None and view.completed.visible
    assert all(c.visible for c in view.chunks if c is not None)  # starts at the last keyframe
    view.show_keyframe(0)
    assert next(c.visible for c in view.chunks if c is not None) is True
    assert not any(c.visible for k, c in enumerate(view.chunks) if c is not None and k > 0)
    assert [f.visible for f in view.frusta] == [True, False, False, False]
    assert tuple(view.frusta[0].color) == CURRENT_RGB
    view.show_keyframe(99)  # clamped to the last
    assert view.keyframe == 3 and tuple(view.frusta[0].color) == KEYFRAME_RGB
    view.map_box.value = False
    view.show_keyframe(2)
    assert not any(c.visible for c in view.chunks if c is not None)


def test_wxyz_and_up_direction():
    quarter = np.array([[0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]], float)  # 90 deg about z
    wxyz, position = wxyz_position(quarter)
    np.testing.assert_allclose(wxyz, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(position, [1, 2, 3])
    # cameras whose image y axis (down) points along world -z: up is +z
    looking_level = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], float)
    np.testing.assert_allclose(up_direction(np.stack([looking_level] * 3)), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(up_direction(np.zeros((0, 4, 4))), [0, 0, 1])
