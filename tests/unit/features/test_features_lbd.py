"""LbdDescriber: each segment described on its octave's pyramid level; undescribable ones dropped."""

import cv2
import feature_scenes as fs
import numpy as np

from mgslam.config.features import LineConfig
from mgslam.features.lines import LbdDescriber, octave_pyramid
from mgslam.ops.lbd import lbd_describe


def test_segments_are_described_on_their_octave_level():
    rgb, _ = fs.render(fs.office_scene(), fs.look_pose(3.0, (0.1, 0.0, 0.2)))
    config = LineConfig(n_levels=2, scale_factor=2)
    pyramid = octave_pyramid(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), config.n_levels, config.scale_factor)
    segs = np.array(
        [[100, 100, 300, 110], [50, 400, 600, 380], [320, 60, 330, 420], [-200, -50, -20, -40]], np.float32
    )
    octave = np.array([0, 1, 1, 0], np.int32)
    desc, kept = LbdDescriber(config).describe(pyramid, segs, octave)
    assert kept.tolist() == [0, 1, 2] and desc.shape == (3, 32) and desc.dtype == np.uint8
    level0, _, _ = lbd_describe(pyramid[0], segs[:1], band_width=config.lbd_band_width)
    level1, _, _ = lbd_describe(pyramid[1], segs[1:3] / 2, band_width=config.lbd_band_width)
    np.testing.assert_array_equal(desc, np.concatenate([level0, level1]))
    empty, none = LbdDescriber(config).describe(pyramid, np.zeros((0, 4), np.float32), np.zeros(0, np.int32))
    assert empty.shape == (0, 32) and none.shape == (0,)
