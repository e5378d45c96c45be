"""Seeded random mutations of a run's config.yaml: every outcome is a config or one ConfigError line."""

from __future__ import annotations

import numpy as np

from mgslam.config import dump_yaml
from mgslam.config.slam import SlamConfig, load_config, slam_preset
from mgslam.errors import ConfigError

#: Bytes a mutation inserts: YAML syntax, quotes, tags, digits, non-ASCII and invalid UTF-8.
ALPHABET = [*b":-[]{}!&*?|>'\"#,.%@` \n\t0123456789eE+_", *b"yes no null ~ !!float !!int", 0xC3, 0xE9, 0xFF]


def _mutate(text: bytes, rng: np.random.Generator) -> bytes:
    data = bytearray(text)
    for _ in range(int(rng.integers(1, 3))):
        at = int(rng.integers(0, len(data)))
        kind = rng.integers(0, 3)
        if kind == 0:
            del data[at : at + int(rng.integers(1, 8))]
        elif kind == 1:
            data[at:at] = bytes(int(rng.choice(ALPHABET)) for _ in range(int(rng.integers(1, 4))))
        else:
            data[at] = int(rng.choice(ALPHABET))
    return bytes(data)


def test_mutated_config_files_load_or_fail_in_one_sentence(tmp_path):
    rng = np.random.default_rng(17)
    original = dump_yaml(slam_preset("paper")).encode()
    path = tmp_path / "config.yaml"
    outcomes = {"loaded": 0, "refused": 0}
    for _ in range(400):
        path.write_bytes(_mutate(original, rng))
        try:
            config = load_config(path)
        except ConfigError as exc:
            message = str(exc)
            assert message.startswith(f"{path}: ") and "\n" not in message, message
            outcomes["refused"] += 1
        else:
            assert isinstance(config, SlamConfig)
            outcomes["loaded"] += 1
    # Nearly every mutation breaks a key, a value or the syntax; a few (a changed digit) still load.
    assert outcomes["loaded"] >= 1 and outcomes["refused"] >= 300, outcomes
