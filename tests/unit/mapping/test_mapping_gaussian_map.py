import math

import numpy as np
import torch

from mgslam.geometry import exp_se3, invert, quat_xyzw_to_matrix
from mgslam.io.ply_gaussians import read_gaussian_ply, write_gaussian_ply
from mgslam.mapping.gaussian_map import PARAM_NAMES, GaussianMap, LearningRates, quat_multiply_xyzw


def random_rows(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        "means": torch.randn(n, 3, generator=g),
        "log_scales": torch.randn(n, 3, generator=g) - 3,
        "quats_xyzw": torch.randn(n, 4, generator=g),
        "opacity_logits": torch.randn(n, generator=g),
        "sh_dc": torch.randn(n, 3, generator=g),
        "semantics": torch.rand(n, 3, generator=g),
    }


def make_map(n=50, anchors=None):
    gmap = GaussianMap(LearningRates(), scene_extent_m=2.0)
    gmap.append(random_rows(n), torch.as_tensor(anchors if anchors is not None else np.arange(n) % 3))
    return gmap


def one_step(gmap):
    loss = sum((p**2).sum() for p in gmap.parameters().values())
    gmap.zero_grad()
    loss.backward()
    gmap.step()


def test_append_and_keep_carry_adam_moments():
    gmap = make_map(10)
    one_step(gmap)
    before = gmap.state_dict()
    gmap.append(random_rows(4, seed=1), 7)
    assert len(gmap) == 14 and gmap.anchor_kf[-4:].tolist() == [7] * 4
    assert gmap.birth_iter[-4:].tolist() == [1] * 4
    state = gmap.state_dict()
    for name in PARAM_NAMES:
        torch.testing.assert_close(state["exp_avg"][name][:10], before["exp_avg"][name], rtol=0, atol=0)
        assert torch.all(state["exp_avg"][name][10:] == 0)
    keep = torch.zeros(14, dtype=torch.bool)
    keep[[1, 3, 12]] = True
    gmap.keep(keep)
    state_kept = gmap.state_dict()
    for name in PARAM_NAMES:
        torch.testing.assert_close(state_kept["params"][name], state["params"][name][keep], rtol=0, atol=0)
        assert torch.equal(state_kept["exp_avg_sq"][name], state["exp_avg_sq"][name][keep])
    one_step(gmap)  # the optimiser still works on the new parameter objects
    assert gmap.step_count == 2


def test_pose_update_moves_exactly_the_anchored_gaussians():
    anchors = np.array([0, 1, 2, 1, 0, 1, 5, 1])
    gmap = make_map(len(anchors), anchors)
    before = {k: v.detach().clone() for k, v in gmap.parameters().items()}
    old_world_from_cam = exp_se3(np.array([0.3, -0.2, 1.0, 0.1, 0.2, -0.3]))
    new_world_from_cam = exp_se3(np.array([0.5, 0.1, 0.9, 0.15, 0.1, -0.2]))
    delta = new_world_from_cam @ invert(old_world_from_cam)
    assert gmap.transform_anchored(1, delta) == 4
    moved = anchors == 1
    after = gmap.parameters()
    for name in PARAM_NAMES:
        if name not in ("means", "quats_xyzw"):
            assert torch.equal(after[name], before[name])
        else:  # untouched rows are bit-identical
            assert torch.equal(after[name][~moved], before[name][~moved])
    means_old = before["means"][moved].double().numpy()
    expected = (means_old @ delta[:3, :3].T + delta[:3, 3]).astype(np.float32)
    np.testing.assert_array_equal(after["means"][moved].detach().numpy(), expected)
    # The Gaussian's position in its keyframe's camera frame is unchanged (it rides with the keyframe).
    in_cam_old = means_old @ invert(old_world_from_cam)[:3, :3].T + invert(old_world_from_cam)[:3, 3]
    new_means = after["means"][moved].detach().double().numpy()
    in_cam_new = new_means @ invert(new_world_from_cam)[:3, :3].T + invert(new_world_from_cam)[:3, 3]
    np.testing.assert_allclose(in_cam_new, in_cam_old, atol=1e-6)
    rot_old = quat_xyzw_to_matrix(before["quats_xyzw"][moved].double().numpy())
    rot_new = quat_xyzw_to_matrix(after["quats_xyzw"][moved].detach().double().numpy())
    np.testing.assert_allclose(rot_new, delta[:3, :3] @ rot_old, atol=1e-6)
    # Norms of the (unnormalised) quaternions are kept.
    np.testing.assert_allclose(after["quats_xyzw"][moved].norm(dim=1).detach(),
                               before["quats_xyzw"][moved].norm(dim=1), rtol=1e-6)


def test_quaternion_product_matches_rotation_composition(rng):
    a, b = rng.normal(size=(5, 4)), rng.normal(size=(5, 4))
    np.testing.assert_allclose(quat_xyzw_to_matrix(quat_multiply_xyzw(a, b)),
                               quat_xyzw_to_matrix(a) @ quat_xyzw_to_matrix(b), atol=1e-12)


def test_ply_round_trip_is_exact(tmp_path):
    gmap = make_map(100)
    one_step(gmap)
    write_gaussian_ply(tmp_path / "map.ply", gmap.to_arrays())
    other = GaussianMap(LearningRates(), scene_extent_m=1.0)
    other.load_arrays(read_gaussian_ply(tmp_path / "map.ply"))
    for name in PARAM_NAMES:
        assert torch.equal(other.parameters()[name], gmap.parameters()[name]), name
    assert torch.equal(other.anchor_kf, gmap.anchor_kf)


def test_state_dict_resume_is_bit_exact():
    a = make_map(30)
    one_step(a)
    b = GaussianMap(LearningRates(), scene_extent_m=1.0)
    b.load_state_dict(a.state_dict())
    for _ in range(3):
        one_step(a)
        one_step(b)
    for name in PARAM_NAMES:
        assert torch.equal(a.parameters()[name], b.parameters()[name]), name
    assert b.scene_extent_m == 2.0 and b.step_count == 4


def test_position_learning_rate_decays_exponentially():
    rates = LearningRates(position_max_steps=100)
    assert math.isclose(rates.position(0, 3.0), 3 * 1.6e-4)
    assert math.isclose(rates.position(50, 3.0), 3 * math.sqrt(1.6e-4 * 1.6e-6))
    assert math.isclose(rates.position(1000, 3.0), 3 * 1.6e-6)


def test_colors_and_size():
    gmap = make_map(10)
    gmap.set_rows("sh_dc", torch.ones(10, dtype=torch.bool), torch.zeros(10, 3))
    torch.testing.assert_close(gmap.colors(), torch.full((10, 3), 0.5))
    assert gmap.nbytes() == 10 * (3 + 3 + 4 + 1 + 3 + 3) * 4 + 10 * 16


def _fit_steps(gmap, target_means, target_quats, n):
    """``n`` Adam steps on a loss that pulls means and quaternions towards targets (anisotropically)."""
    weights = torch.tensor([1.0, 3.0, 0.5])
    for _ in range(n):
        p = gmap.parameters()
        loss = ((p["means"] - target_means) ** 2 * weights).sum()
        loss = loss + ((p["quats_xyzw"] - target_quats) ** 4).sum()
        gmap.zero_grad()
        loss.backward()
        gmap.step()


def test_pose_update_rotates_the_adam_moments_so_optimisation_continues_as_in_the_old_frame():
    # A half turn about z (with a translation) permutes coordinates up to sign: Adam is then exactly
    # equivariant, so "optimise, move, optimise" must equal "optimise the moved problem throughout".
    delta = exp_se3(np.array([0.3, -0.1, 0.2, 0.0, 0.0, math.pi]))
    rot = torch.from_numpy(delta[:3, :3]).float()
    q_delta = torch.tensor([0.0, 0.0, 1.0, 0.0])
    rows = random_rows(6, seed=4)
    targets = random_rows(6, seed=5)
    shift = torch.from_numpy(delta[:3, 3]).float()

    def turned(quats):
        return torch.from_numpy(quat_multiply_xyzw(q_delta.numpy(), quats.numpy())).float()

    moved_rows = dict(rows, means=rows["means"] @ rot.T + shift, quats_xyzw=turned(rows["quats_xyzw"]))
    moved_targets = (targets["means"] @ rot.T + shift, turned(targets["quats_xyzw"]))
    weights_in_new_frame = torch.tensor([1.0, 3.0, 0.5])  # a half turn about z keeps the axes' weights
    assert torch.equal((rot * rot) @ weights_in_new_frame, weights_in_new_frame)

    gmap = GaussianMap(LearningRates(), scene_extent_m=2.0)
    gmap.append(rows, 0)
    _fit_steps(gmap, targets["means"], targets["quats_xyzw"], 5)
    assert gmap.transform_anchored(0, delta) == 6
    _fit_steps(gmap, *moved_targets, 5)

    twin = GaussianMap(LearningRates(), scene_extent_m=2.0)
    twin.append(moved_rows, 0)
    _fit_steps(twin, *moved_targets, 10)
    for name in ("means", "quats_xyzw"):
        torch.testing.assert_close(gmap.parameters()[name], twin.parameters()[name], rtol=1e-5, atol=1e-6)
