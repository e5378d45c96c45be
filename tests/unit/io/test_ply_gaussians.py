import numpy as np
import pytest

from mgslam.errors import DatasetError
from mgslam.io.ply_gaussians import (
    SH_C0,
    GaussianArrays,
    read_gaussian_ply,
    rgb_to_sh_dc,
    sh_dc_to_rgb,
    write_gaussian_ply,
)


def random_arrays(rng, n=257, semantics=True):
    return GaussianArrays(
        means=rng.normal(size=(n, 3)).astype(np.float32),
        log_scales=rng.normal(-3, 1, size=(n, 3)).astype(np.float32),
        quats_xyzw=rng.normal(size=(n, 4)).astype(np.float32),
        opacity_logits=rng.normal(size=n).astype(np.float32),
        sh_dc=rng.normal(size=(n, 3)).astype(np.float32),
        semantics=rng.random((n, 3)).astype(np.float32) if semantics else None,
        anchor_kf=rng.integers(0, 1000, n).astype(np.int32) if semantics else None,
    )


def test_round_trip_is_bit_exact(tmp_path, rng):
    arrays = random_arrays(rng)
    write_gaussian_ply(tmp_path / "m.ply", arrays)
    back = read_gaussian_ply(tmp_path / "m.ply")
    for name in ("means", "log_scales", "quats_xyzw", "opacity_logits", "sh_dc", "semantics", "anchor_kf"):
        np.testing.assert_array_equal(getattr(back, name), getattr(arrays, name), err_msg=name)
        assert getattr(back, name).dtype == getattr(arrays, name).dtype


def test_header_is_the_3dgs_layout_with_wxyz_rotation(tmp_path, rng):
    arrays = random_arrays(rng, n=2)
    write_gaussian_ply(tmp_path / "m.ply", arrays)
    raw = (tmp_path / "m.ply").read_bytes()
    header = raw[: raw.index(b"end_header")].decode().splitlines()
    props = [line.split()[-1] for line in header if line.startswith("property")]
    assert header[1] == "format binary_little_endian 1.0"
    assert props[:17] == ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
                          "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
    assert props[17:] == ["semantic_0", "semantic_1", "semantic_2", "anchor_kf"]
    data = np.frombuffer(raw[raw.index(b"end_header\n") + 11:], dtype="<f4").reshape(2, 21)
    np.testing.assert_array_equal(data[:, 13], arrays.quats_xyzw[:, 3])  # rot_0 = w
    np.testing.assert_array_equal(data[:, 14:17], arrays.quats_xyzw[:, :3])


def test_viewer_only_file_and_missing_extras(tmp_path, rng):
    arrays = random_arrays(rng, semantics=False)
    write_gaussian_ply(tmp_path / "m.ply", random_arrays(rng), extras=False)
    assert b"semantic_0" not in (tmp_path / "m.ply").read_bytes()[:2000]
    write_gaussian_ply(tmp_path / "n.ply", arrays)
    back = read_gaussian_ply(tmp_path / "n.ply")
    assert back.semantics is None and back.anchor_kf is None
    np.testing.assert_array_equal(back.means, arrays.means)


def test_reads_ascii_and_foreign_properties(tmp_path):
    text = ("ply\nformat ascii 1.0\nelement vertex 1\n"
            + "".join(f"property float {p}\n" for p in
                      ["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "f_rest_0", "opacity",
                       "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"])
            + "end_header\n1 2 3 0.1 0.2 0.3 9 0.5 -1 -2 -3 1 0 0 0\n")
    (tmp_path / "a.ply").write_text(text)
    back = read_gaussian_ply(tmp_path / "a.ply")
    np.testing.assert_allclose(back.quats_xyzw, [[0, 0, 0, 1]])
    np.testing.assert_allclose(back.means, [[1, 2, 3]])
    np.testing.assert_allclose(back.log_scales, [[-1, -2, -3]])


def test_colour_convention():
    np.testing.assert_allclose(rgb_to_sh_dc(np.array([0.5, 1.0])), [0.0, 0.5 / SH_C0], rtol=1e-6)
    rgb = np.linspace(0, 1, 11, dtype=np.float32)
    np.testing.assert_allclose(sh_dc_to_rgb(rgb_to_sh_dc(rgb)), rgb, atol=1e-6)


def test_bad_files_raise_dataset_errors(tmp_path, rng):
    with pytest.raises(DatasetError, match="not found"):
        read_gaussian_ply(tmp_path / "none.ply")
    (tmp_path / "x.ply").write_bytes(b"hello")
    with pytest.raises(DatasetError, match="not a PLY"):
        read_gaussian_ply(tmp_path / "x.ply")
    write_gaussian_ply(tmp_path / "t.ply", random_arrays(rng))
    raw = (tmp_path / "t.ply").read_bytes()
    (tmp_path / "t.ply").write_bytes(raw[:-10])
    with pytest.raises(DatasetError, match="truncated"):
        read_gaussian_ply(tmp_path / "t.ply")
    (tmp_path / "p.ply").write_text("ply\nformat binary_little_endian 1.0\nelement vertex 0\n"
                                    "property float x\nend_header\n")
    with pytest.raises(DatasetError, match="missing properties y, z, f_dc_0"):
        read_gaussian_ply(tmp_path / "p.ply")
