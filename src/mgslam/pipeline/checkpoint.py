"""Checkpoints of a run: the mapper state and how many mapping messages it contains.

Written atomically (``torch.save`` to a temporary file, then rename), so a kill at any moment
leaves the previous checkpoint or the new one.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
from dataclasses import dataclass
from pathlib import Path

import torch

from mgslam.config import dump_yaml
from mgslam.config.slam import SlamConfig
from mgslam.errors import ConfigError, MgslamError
from mgslam.utils.atomic import atomic_write_bytes, atomic_write_text

logger = logging.getLogger(__name__)


@dataclass
class CheckpointState:
    """What :meth:`Checkpoint.load` restores."""

    n_messages: int
    mapper_state: dict | None


class Checkpoint:
    """``checkpoint/``: ``state.json`` (message count, config) and ``mapper.pt``."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    @property
    def state_path(self) -> Path:
        return self.root / "state.json"

    @property
    def mapper_path(self) -> Path:
        return self.root / "mapper.pt"

    def clear(self) -> None:
        for path in (self.state_path, self.mapper_path):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()

    def save(self, n_messages: int, mapper_state: dict | None, config: SlamConfig | None = None) -> None:
        """Writes the mapper state first, then the state file that points at it."""
        if mapper_state is not None:
            buffer = io.BytesIO()
            torch.save(mapper_state, buffer)
            atomic_write_bytes(self.mapper_path, buffer.getvalue())
        state = {"n_messages": int(n_messages), "has_mapper": mapper_state is not None}
        if config is not None:
            state["config_yaml"] = dump_yaml(config)
        atomic_write_text(self.state_path, json.dumps(state, indent=2) + "\n")

    def load(self, config: SlamConfig) -> CheckpointState | None:
        """The saved state, or None when there is none; the config must be the one saved."""
        if not self.state_path.is_file():
            return None
        try:
            state = json.loads(self.state_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise MgslamError(f"{self.state_path}: checkpoint state is not valid JSON ({exc})") from exc
        saved_yaml = state.get("config_yaml")
        if saved_yaml is not None and saved_yaml != dump_yaml(config):
            raise ConfigError(
                f"{self.state_path}: the run was started with another configuration; resume with "
                f"--config {self.root.parent / 'config.yaml'}"
            )
        mapper_state = None
        if state.get("has_mapper"):
            try:
                mapper_state = torch.load(self.mapper_path, weights_only=False)
            except (OSError, RuntimeError, EOFError) as exc:
                raise MgslamError(f"{self.mapper_path}: cannot read the mapper checkpoint ({exc})") from exc
        return CheckpointState(n_messages=int(state["n_messages"]), mapper_state=mapper_state)
