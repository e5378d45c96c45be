"""Hypothesis strategies of parser inputs: valid files, their mutations, and files built from tokens.

Every strategy yields ``bytes`` (the file content). Valid seeds are written by mgslam's own
writers, so a mutation starts from what a real file looks like.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import cv2
import numpy as np
import yaml
from hypothesis import strategies as st

from mgslam.datasets.synthetic.ply import write_labelled_mesh_ply
from mgslam.io.ply_gaussians import GaussianArrays, write_gaussian_ply
from mgslam.io.trajectory import format_tum_trajectory

#: Tokens that break naive number and list parsing.
AWKWARD_TOKENS = (
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "Infinity",
    "1e400",
    "-1e400",
    "1e-400",
    "0x1f",
    "1_000",
    "+",
    "-",
    ".",
    "..",
    "1.2.3",
    "1,5",
    "١٢",
    "²",
    "0",
    "-0",
    "00",
    "1e",
    "e5",
    "9" * 400,
    "#",
    "//",
    "\\",
    "\x00",
    "\ufeff",
    "\u2028",
    "rgb/0.png",
    "depth/0.png",
    "../x",
    "/",
    "~",
    "true",
    "null",
    "[]",
    "{}",
)
#: YAML tags, explicit and unusual.
YAML_TAGS = (
    "!!float",
    "!!int",
    "!!str",
    "!!bool",
    "!!null",
    "!!timestamp",
    "!!binary",
    "!!set",
    "!!omap",
    "!!python/object:os.system",
    "!!map",
    "!!seq",
    "!custom",
    "&a",
    "*a",
    "*nope",
)
CALIBRATION_KEYS = (
    "fx",
    "fy",
    "cx",
    "cy",
    "width",
    "height",
    "depth_scale",
    "distortion",
    "k1",
    "k2",
    "p1",
    "p2",
    "k3",
    "camera",
    "w",
    "h",
    "scale",
)
PLY_TYPES = (
    "float",
    "float32",
    "double",
    "uchar",
    "int",
    "int32",
    "short",
    "uint",
    "char",
    "list",
    "half",
    "",
)
GAUSSIAN_PROPERTIES = (
    "x",
    "y",
    "z",
    "nx",
    "ny",
    "nz",
    "f_dc_0",
    "f_dc_1",
    "f_dc_2",
    "opacity",
    "scale_0",
    "scale_1",
    "scale_2",
    "rot_0",
    "rot_1",
    "rot_2",
    "rot_3",
    "semantic_0",
    "anchor_kf",
)


def _numbers() -> st.SearchStrategy[str]:
    return st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.floats(-1e3, 1e3).map(lambda v: f"{v:.6f}"),
        st.integers(-(2**70), 2**70).map(str),
    )


def tokens() -> st.SearchStrategy[str]:
    return st.one_of(_numbers(), st.sampled_from(AWKWARD_TOKENS), st.text(max_size=8))


def token_lines(min_tokens: int = 0, max_tokens: int = 10) -> st.SearchStrategy[bytes]:
    """Lines of tokens joined by odd separators; sometimes a comment, sometimes CRLF."""
    line = st.lists(tokens(), min_size=min_tokens, max_size=max_tokens).flatmap(
        lambda words: st.sampled_from([" ", "\t", ",", "  ", ", "]).map(lambda sep: sep.join(words))
    )
    line = st.one_of(line, line.map(lambda text: "# " + text))
    return st.tuples(st.lists(line, max_size=12), st.sampled_from(["\n", "\r\n", "\r"])).map(
        lambda parts: parts[1].join(parts[0]).encode("utf-8", errors="surrogatepass")
    )


@st.composite
def mutated(draw, seeds: list[bytes]) -> bytes:
    """One of ``seeds`` after a few byte edits, line duplications or a truncation."""
    data = bytearray(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(0, 6))):
        kind = draw(st.sampled_from(["insert", "delete", "replace", "truncate", "duplicate", "token"]))
        at = draw(st.integers(0, len(data)))
        if kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        elif kind == "delete":
            del data[at : at + draw(st.integers(1, 16))]
        elif kind == "replace" and at < len(data):
            data[at] = draw(st.integers(0, 255))
        elif kind == "truncate":
            del data[at:]
        elif kind == "duplicate":
            end = data.find(b"\n", at)
            data[at:at] = data[at : end + 1 if end >= 0 else len(data)]
        else:
            data[at:at] = draw(tokens()).encode("utf-8", errors="surrogatepass")
    return bytes(data)


def trajectory_seed() -> bytes:
    rng = np.random.default_rng(0)
    poses = np.tile(np.eye(4), (4, 1, 1))
    poses[:, :3, 3] = rng.normal(size=(4, 3))
    return format_tum_trajectory(np.arange(4) / 30.0, poses, header="seed").encode()


LIST_SEED = b"# rgb\n# timestamp filename\n0.000000 rgb/0.png\n0.033333 rgb/1.png\n"
ASSOCIATIONS_SEEDS = [
    b"0.0 rgb/0.png 0.001 depth/0.png\n0.033 rgb/1.png 0.034 depth/1.png\n",
    b"1 depth/1.png 1 rgb/1.png\n2 depth/2.png 2 rgb/2.png\n",
]
MATRIX_SEED = "\n".join(" ".join(f"{v:.6f}" for v in np.eye(4).reshape(-1)) for _ in range(3)).encode()
CALIBRATION = {
    "fx": 30.0,
    "fy": 30.0,
    "cx": 15.5,
    "cy": 11.5,
    "width": 32,
    "height": 24,
    "depth_scale": 5000.0,
    "distortion": [0.1, -0.2, 0.0, 0.0, 0.01],
}


def calibration_values() -> st.SearchStrategy[dict]:
    """Mappings over the calibration keys with values of every JSON/YAML kind."""
    scalar = st.one_of(
        st.none(), st.booleans(), st.integers(-(2**70), 2**70), st.floats(allow_nan=True), st.text(max_size=6)
    )
    value = st.recursive(
        scalar,
        lambda inner: st.lists(inner, max_size=15) | st.dictionaries(st.text(max_size=4), inner, max_size=3),
        max_leaves=20,
    )
    changes = st.dictionaries(st.sampled_from(CALIBRATION_KEYS), value, max_size=5)
    dropped = st.sets(st.sampled_from(tuple(CALIBRATION)), max_size=3)
    return st.tuples(changes, dropped).map(
        lambda cd: {k: v for k, v in CALIBRATION.items() if k not in cd[1]} | cd[0]
    )


def json_files() -> st.SearchStrategy[bytes]:
    valid = calibration_values().map(lambda values: json.dumps(values).encode())
    return st.one_of(valid, mutated([json.dumps(CALIBRATION).encode()]), token_lines())


@st.composite
def _tagged_yaml(draw) -> bytes:
    lines = []
    for key in draw(st.lists(st.sampled_from(CALIBRATION_KEYS), max_size=8)):
        tag = draw(st.sampled_from(("", *YAML_TAGS)))
        lines.append(f"{key}: {tag} {draw(tokens())}".rstrip())
    return "\n".join(lines).encode("utf-8", errors="surrogatepass")


def yaml_files() -> st.SearchStrategy[bytes]:
    valid = calibration_values().map(lambda values: yaml.safe_dump(values, allow_unicode=True).encode())
    seed = yaml.safe_dump(CALIBRATION).encode()
    return st.one_of(valid, mutated([seed]), _tagged_yaml(), token_lines())


def _written(write) -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "seed.ply"
        write(path)
        return path.read_bytes()


def gaussian_ply_seeds() -> list[bytes]:
    rng = np.random.default_rng(0)
    n = 3
    arrays = GaussianArrays(
        means=rng.normal(size=(n, 3)).astype(np.float32),
        log_scales=rng.normal(size=(n, 3)).astype(np.float32),
        quats_xyzw=rng.normal(size=(n, 4)).astype(np.float32),
        opacity_logits=rng.normal(size=n).astype(np.float32),
        sh_dc=rng.normal(size=(n, 3)).astype(np.float32),
        semantics=rng.random((n, 2)).astype(np.float32),
        anchor_kf=np.arange(n, dtype=np.int32),
    )
    binary = _written(lambda p: write_gaussian_ply(p, arrays))
    header = ["ply", "format ascii 1.0", f"element vertex {n}"] + [
        f"property float {name}" for name in GAUSSIAN_PROPERTIES[:17]
    ]
    rows = [" ".join(f"{v:.4f}" for v in rng.normal(size=17)) for _ in range(n)]
    ascii_ply = ("\n".join([*header, "end_header", *rows]) + "\n").encode()
    return [binary, ascii_ply]


@st.composite
def _ply_headers(draw) -> bytes:
    lines = [
        "ply",
        f"format {draw(st.sampled_from(['ascii', 'binary_little_endian', 'binary_big_endian', 'x']))} 1.0",
    ]
    for _ in range(draw(st.integers(0, 3))):
        count = draw(st.one_of(st.integers(-3, 2**40).map(str), tokens()))
        lines.append(f"element {draw(st.sampled_from(['vertex', 'face', 'edge']))} {count}")
        for _ in range(draw(st.integers(0, 20))):
            kind = draw(st.sampled_from(PLY_TYPES))
            name = draw(st.one_of(st.sampled_from(GAUSSIAN_PROPERTIES), st.text(max_size=5)))
            lines.append(f"property {kind} {name}")
    lines.append(draw(st.sampled_from(["end_header", "end_header\r", "comment end_header", "end_headerx"])))
    body = draw(st.one_of(st.binary(max_size=600), token_lines()))
    return ("\n".join(lines) + "\n").encode("utf-8", errors="surrogatepass") + body


def gaussian_ply_files() -> st.SearchStrategy[bytes]:
    return st.one_of(mutated(gaussian_ply_seeds()), _ply_headers())


def mesh_ply_files() -> st.SearchStrategy[bytes]:
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.float32)
    seed = _written(
        lambda p: write_labelled_mesh_ply(
            p, vertices, np.array([[0, 1, 2]]), np.array([3], np.uint8), np.array([[1, 2, 3]], np.uint8)
        )
    )
    return st.one_of(mutated([seed]), _ply_headers())


def image_seeds(suffix: str) -> list[bytes]:
    """A small depth PNG (16-bit) or colour image (8-bit, 3 channels) encoded as ``suffix``."""
    rng = np.random.default_rng(0)
    if suffix == ".png":
        images = [
            rng.integers(0, 20000, (6, 8), dtype=np.uint16),
            rng.integers(0, 256, (6, 8, 3), dtype=np.uint8),
        ]
    else:
        images = [rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)]
    return [cv2.imencode(suffix, image)[1].tobytes() for image in images]


def image_files(suffix: str) -> st.SearchStrategy[bytes]:
    return st.one_of(mutated(image_seeds(suffix)), st.binary(max_size=200))


def text_files(seeds: list[bytes]) -> st.SearchStrategy[bytes]:
    return st.one_of(mutated(seeds), token_lines(), st.binary(max_size=300))
