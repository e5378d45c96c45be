"""The checkpoint of a run: the mapper state, how many mapping messages it contains, the stages done.

Everything is one file, ``checkpoint/checkpoint.npz`` (:mod:`mgslam.io.checkpoint_file`: plain
arrays and a JSON header, versioned, never a pickle), written atomically, so a kill at any moment
leaves the previous checkpoint or the new one, and the message count always belongs to the mapper
state beside it. The header's ``meta``:

- ``n_messages``: mapping messages the saved mapper state contains;
- ``stages_done``: names of the finished stages of :mod:`mgslam.pipeline.stages`, in order;
- ``complete``: the run wrote its final outputs;
- ``config_yaml``: the run's configuration (a resume must use the same);
- ``run_metrics``: the run's own metrics.json sections (:class:`mgslam.io.run_dir.RunDirectory`
  rebuilds a corrupt metrics.json from them); ``refine_stats``: the refinement's figures.
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass, field
from pathlib import Path

import torch

from mgslam.config import dump_yaml
from mgslam.config.slam import SlamConfig
from mgslam.errors import ConfigError
from mgslam.io.checkpoint_file import (
    read_checkpoint,
    refuse_legacy_checkpoint,
    rewrite_checkpoint_meta,
    write_checkpoint,
)

logger = logging.getLogger(__name__)


@dataclass
class CheckpointState:
    """What :meth:`Checkpoint.load` restores (see the module docstring for the fields)."""

    n_messages: int = 0
    mapper_state: dict | None = None
    stages_done: list[str] = field(default_factory=list)
    complete: bool = False
    run_metrics: dict | None = None
    refine_stats: dict = field(default_factory=dict)

    def meta(self, config: SlamConfig) -> dict:
        return {
            "n_messages": int(self.n_messages),
            "stages_done": list(self.stages_done),
            "complete": bool(self.complete),
            "config_yaml": dump_yaml(config),
            "run_metrics": self.run_metrics,
            "refine_stats": self.refine_stats,
        }


def _tensor(array):
    return torch.from_numpy(array.copy())


class Checkpoint:
    """``checkpoint/checkpoint.npz`` of one run (see the module docstring).

    Args:
        root: the ``checkpoint/`` folder.
        config: the run's configuration, saved with every write and checked on load.
    """

    def __init__(self, root: Path, config: SlamConfig) -> None:
        self.root = Path(root)
        self.config = config

    @property
    def path(self) -> Path:
        return self.root / "checkpoint.npz"

    def clear(self) -> None:
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()

    def save(self, state: CheckpointState) -> None:
        """Writes ``state`` with its mapper state (the one file, atomically)."""
        write_checkpoint(self.path, state.meta(self.config), state.mapper_state)

    def save_meta(self, state: CheckpointState) -> None:
        """Writes ``state``'s header and keeps the mapper state already in the file."""
        if self.path.is_file():
            rewrite_checkpoint_meta(self.path, state.meta(self.config))
        else:
            self.save(state)

    def load(self, *, with_mapper: bool = True) -> CheckpointState | None:
        """The saved state (without its mapper state unless ``with_mapper``), or None when there is none.

        Raises:
            CheckpointError: the file is corrupt, of another version, or of the old pickle kind.
            ConfigError: the checkpoint was written with another configuration.
        """
        refuse_legacy_checkpoint(self.root)
        if not self.path.is_file():
            return None
        data = read_checkpoint(self.path, tensor_from_array=_tensor, meta_only=not with_mapper)
        meta = data.meta
        if meta.get("config_yaml") != dump_yaml(self.config):
            raise ConfigError(
                f"{self.path}: the run was started with another configuration; resume with "
                f"--config {self.root.parent / 'config.yaml'}"
            )
        return CheckpointState(
            n_messages=int(meta["n_messages"]),
            mapper_state=data.tree,
            stages_done=list(meta.get("stages_done", [])),
            complete=bool(meta.get("complete", False)),
            run_metrics=meta.get("run_metrics"),
            refine_stats=dict(meta.get("refine_stats") or {}),
        )
