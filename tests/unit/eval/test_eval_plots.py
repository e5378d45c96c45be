import numpy as np
from PIL import Image

from mgslam.eval.plots import plane_of_largest_extent, plot_trajectory_evaluation
from mgslam.eval.trajectory import evaluate_trajectory
from mgslam.geometry import exp_se3


def test_plane_of_largest_extent_is_the_flat_plane(rng):
    # Points spread over x and z, thin in y (a camera carried at constant height, y down).
    points = np.column_stack([rng.uniform(-3, 3, 200), rng.normal(0, 0.01, 200), rng.uniform(-1, 1, 200)])
    axes = plane_of_largest_extent(points)
    np.testing.assert_allclose(np.abs(axes @ [0, 1, 0]), 0, atol=0.02)
    np.testing.assert_allclose(axes @ axes.T, np.eye(2), atol=1e-12)


def test_plot_is_a_png_written_atomically(tmp_path, rng):
    t = np.linspace(0, 2 * np.pi, 80)
    gt = np.tile(np.eye(4), (80, 1, 1))
    gt[:, :3, 3] = np.column_stack([np.cos(t), 0.1 * np.sin(3 * t), np.sin(t)])
    est = exp_se3([0.2, 0, 0.1, 0, 0.3, 0]) @ gt
    est[:, :3, 3] += rng.normal(0, 0.01, (80, 3))
    ts = np.arange(80) / 30
    evaluation = evaluate_trajectory(ts, gt, ts, est)
    out = tmp_path / "plots" / "run_ate.png"
    assert plot_trajectory_evaluation(evaluation, out, title="test") == out
    with Image.open(out) as image:
        assert image.format == "PNG" and image.size[0] > 800 and image.size[1] > 400
    assert [p.name for p in out.parent.iterdir()] == ["run_ate.png"]  # no temporary file left
