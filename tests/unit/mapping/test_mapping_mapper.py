from dataclasses import replace

import numpy as np
import pytest
import torch

from mgslam.config.mapping import MappingConfig
from mgslam.geometry import exp_se3
from mgslam.io.checkpoint_file import read_checkpoint, write_checkpoint
from mgslam.io.ply_gaussians import SH_C0, read_gaussian_ply
from mgslam.mapping import Mapper
from mgslam.mapping.gaussian_map import PARAM_NAMES
from mgslam.mapping.mapper import _Plateau, _ViewPicker
from mgslam.render import GaussianParams, render

FAST = replace(MappingConfig(), iters_per_keyframe=4, densify_every=2, window_recent=1, window_random=1)


def add(mapper, wall, kf_id, x_m):
    frame = wall.frame(kf_id, wall.pose(x_m))
    return mapper.add_keyframe(kf_id, frame, frame.world_from_cam)


def test_pose_update_moves_the_anchored_gaussians_with_their_keyframe(wall):
    mapper = Mapper(wall.camera, replace(FAST, iters_per_keyframe=0), seed=0)
    add(mapper, wall, 0, 0.0)
    add(mapper, wall, 1, 0.4)  # inserts only where keyframe 0 did not see the wall
    gmap = mapper.gaussian_map
    anchors = gmap.anchor_kf.clone()
    assert set(anchors.tolist()) == {0, 1}
    before = {name: p.detach().clone() for name, p in gmap.parameters().items()}
    new_pose = exp_se3(np.array([0.05, -0.02, 0.1, 0.02, -0.03, 0.04])) @ wall.pose(0.4)
    moved = mapper.apply_pose_updates({1: new_pose, 99: np.eye(4)})
    assert moved == int((anchors == 1).sum())
    np.testing.assert_array_equal(mapper.keyframes[1].world_from_cam, new_pose)
    for name in PARAM_NAMES:
        assert torch.equal(gmap.parameters()[name][anchors == 0], before[name][anchors == 0]), name
    assert not torch.equal(gmap.means[anchors == 1], before["means"][anchors == 1])
    # Seen from its new pose, keyframe 1's own Gaussians look exactly as they did from the old pose.
    def render_kf1(params, pose):
        rows = {name: value[anchors == 1].detach() for name, value in params.items()}
        colors = (rows["sh_dc"] * SH_C0 + 0.5).clamp(0, 1)
        gaussians = GaussianParams(rows["means"], rows["log_scales"], rows["quats_xyzw"],
                                   rows["opacity_logits"], colors, rows["semantics"])
        return render(gaussians, wall.camera, pose)

    old_view = render_kf1(before, wall.pose(0.4))
    new_view = render_kf1(gmap.parameters(), new_pose)
    assert float(old_view.alpha.detach().mean()) > 0.1
    for image in ("color", "depth", "alpha"):  # a fragment may cross the 1/255 alpha cut-off: tiny diffs
        diff = (getattr(new_view, image) - getattr(old_view, image)).abs().detach()
        assert float(diff.max()) < 0.01 and float(diff.mean()) < 1e-5, image


def test_resume_from_a_checkpoint_gives_the_same_map(wall, tmp_path):
    full = Mapper(wall.camera, FAST, seed=3)
    for kf_id, x in enumerate([0.0, 0.1, 0.2]):
        add(full, wall, kf_id, x)
    first = Mapper(wall.camera, FAST, seed=3)
    add(first, wall, 0, 0.0)
    # Through the checkpoint file: plain arrays only, no pickle.
    write_checkpoint(tmp_path / "c.npz", {}, first.state_dict())
    resumed = Mapper(wall.camera, FAST, seed=123)
    resumed.load_state_dict(read_checkpoint(tmp_path / "c.npz", tensor_from_array=torch.from_numpy).tree)
    add(resumed, wall, 1, 0.1)
    add(resumed, wall, 2, 0.2)
    for name in PARAM_NAMES:
        assert torch.equal(resumed.gaussian_map.parameters()[name], full.gaussian_map.parameters()[name])
    assert torch.equal(resumed.gaussian_map.anchor_kf, full.gaussian_map.anchor_kf)


def test_save_ply_and_stats(wall, tmp_path):
    mapper = Mapper(wall.camera, FAST, seed=0)
    stats = add(mapper, wall, 0, 0.0)
    assert stats["n_gaussians"] == len(mapper.gaussian_map) > 0
    assert stats["n_inserted"] == pytest.approx(64 * 48 / 8, rel=0.25)
    assert stats["iters"] == 4 and stats["ms"] > 0 and np.isfinite(stats["loss"])
    mapper.save_ply(tmp_path / "map.ply")
    arrays = read_gaussian_ply(tmp_path / "map.ply")
    np.testing.assert_array_equal(arrays.means, mapper.gaussian_map.means.detach().numpy())
    assert mapper.map_nbytes() == mapper.gaussian_map.nbytes()
    with pytest.raises(ValueError, match="already added"):
        add(mapper, wall, 0, 0.0)
    frame = wall.frame(1, wall.pose(0.1))
    assert mapper.add_keyframe(1, frame, frame.world_from_cam, n_iters=2)["iters"] == 2
    assert mapper.n_gaussians == len(mapper.gaussian_map)


def _psnr(out, rgb_uint8):
    mse = float(((out.color.clamp(0, 1) - torch.from_numpy(rgb_uint8 / 255.0).float()) ** 2).mean())
    return -10 * np.log10(mse)


def test_wall_is_reconstructed_for_training_and_novel_views(wall):
    config = replace(MappingConfig(), iters_per_keyframe=60, refine_iters=60)
    mapper = Mapper(wall.camera, config, seed=0)
    for kf_id, x in enumerate([0.0, 0.15, 0.3]):
        add(mapper, wall, kf_id, x)
    mapper.refine()
    for x in (0.0, 0.15, 0.3):
        out = mapper.render_view(wall.pose(x))
        assert _psnr(out, wall.frame(0, wall.pose(x)).rgb) >= 30.0
        depth = (out.depth / out.alpha.clamp_min(1e-6))[out.alpha > 0.5]
        assert float((depth - wall.wall_z_m).abs().mean()) < 0.01
    novel = wall.pose(0.08, 0.03)
    assert _psnr(mapper.render_view(novel), wall.frame(0, novel).rgb) >= 28.0


@pytest.mark.shared_data
def test_icl_office_training_views_reach_25db_at_160x120(shared_sequence):
    from mgslam.datasets import open_sequence

    sequence = open_sequence(shared_sequence("icl_office_kt0"))
    config = replace(MappingConfig(), resolution_scale=0.25, iters_per_keyframe=40)
    mapper = Mapper(sequence.camera, config, seed=0)
    frames = [sequence[i] for i in (0, 10, 20)]
    for frame in frames:
        mapper.add_keyframe(frame.index, frame, frame.world_from_cam)
    for frame in frames:
        cam = mapper.map_camera
        target = mapper.keyframes[frame.index].targets(config, cam.width, cam.height)
        out = mapper.render_view(frame.world_from_cam, mapper.map_camera)
        assert _psnr(out, np.round(target.rgb.numpy() * 255)) >= 25.0, frame.index


def test_half_resolution_mapping_with_full_resolution_refinement(wall):
    config = replace(FAST, resolution_scale=0.5, refine_resolution_scale=1.0, refine_iters=3)
    mapper = Mapper(wall.camera, config, seed=0)
    stats = add(mapper, wall, 0, 0.0)
    assert (mapper.map_camera.width, mapper.map_camera.height) == (32, 24)
    assert stats["n_inserted"] == pytest.approx(32 * 24 / 8, rel=0.3)
    assert mapper.keyframes[0].size == (64, 48)
    # Colour at the refinement's full size, depth and labels at the mapping size.
    assert mapper.keyframes[0].depth_m.shape == mapper.keyframes[0].semantics.shape == (24, 32)
    assert mapper.keyframe_nbytes() == 64 * 48 * 3 + 32 * 24 * (4 + 1)
    full = Mapper(wall.camera, replace(config, full_resolution_depth=True), seed=0)
    add(full, wall, 0, 0.0)
    assert full.keyframe_nbytes() == 64 * 48 * (3 + 4 + 1)
    target = mapper.keyframes[0].targets(config)  # upsampled depth: the wall's, exactly
    assert target.depth_m.shape == (48, 64) and torch.all(target.depth_m == wall.wall_z_m)
    assert mapper.refine()["iters"] == 3
    small = Mapper(wall.camera, replace(config, refine_resolution_scale=0.5), seed=0)
    add(small, wall, 0, 0.0)
    assert small.keyframes[0].size == (32, 24)


def test_a_keyframe_stops_optimising_when_its_loss_plateaus(wall):
    config = replace(FAST, iters_per_keyframe=120, densify_every=0, current_fraction=1.0)
    full = Mapper(wall.camera, config, seed=0)
    stopped = Mapper(wall.camera, replace(config, plateau_window=5, plateau_min_gain=0.06), seed=0)
    full_stats, stopped_stats = add(full, wall, 0, 0.0), add(stopped, wall, 0, 0.0)
    assert full_stats["iters"] == 120
    assert 10 <= stopped_stats["iters"] < 120
    # It stopped where 5 more steps gained under 6 % (the full count goes on, more slowly).
    assert full_stats["loss"] < stopped_stats["loss"] < 2.5 * full_stats["loss"]
    losses = [1.0] * 10
    plateau = _Plateau(5, 0.02)
    assert [plateau.add(x) for x in losses] == [False] * 9 + [True]
    falling = _Plateau(5, 0.02)
    assert not any(falling.add(0.9**t) for t in range(40))  # 5 steps of -10 % each: never flat
    assert not any(_Plateau(0, 0.02).add(1.0) for _ in range(40))  # window 0: off


def test_loss_weighted_refinement_draws_views_in_proportion_to_their_loss():
    picker = _ViewPicker([3, 5, 8], None, MappingConfig(), torch.Generator().manual_seed(0), weighted=True)
    assert [picker.pick(it) for it in range(3)] == [3, 5, 8]  # the first pass is round robin
    for kf_id, loss in ((3, 0.1), (5, 0.3), (8, 0.0)):
        picker.observed(kf_id, loss)
    draws = [picker.pick(it) for it in range(3, 4003)]
    assert draws.count(8) == 0
    assert draws.count(5) / len(draws) == pytest.approx(0.75, abs=0.03)
    plain = _ViewPicker([3, 5, 8], None, MappingConfig(), torch.Generator(), weighted=False)
    plain.observed(5, 9.0)
    assert [plain.pick(it) for it in range(3, 9)] == [3, 5, 8, 3, 5, 8]
