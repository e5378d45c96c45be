"""The stages of a run, in order, each with a "done" marker in the checkpoint; what resume re-runs.

A run is an ordered list of named :class:`Stage`\\ s (:meth:`mgslam.pipeline.system.SlamSystem.stages`):

1. ``mapping``: track every frame; the worker maps every keyframe; checkpoints every
   ``checkpoint_every_keyframes`` keyframes (the mapper state and its message count);
2. ``refinement``: the final refinement of the map; checkpointed when done;
3. ``outputs``: trajectory.txt, keyframes.txt, map.ply, metrics.json; the run is then complete;
4. ``structure``: structure.json and map_completed.ply, the floor and ceiling completed
   (:mod:`mgslam.pipeline.structure_stage`; a failure is a warning, the other outputs stay);
5. ``mesh``: mesh.ply and the TSDF baseline mesh_tsdf.ply from the completed map, else the map
   (:mod:`mgslam.pipeline.mesh_stage`; likewise);
6. ``evaluation`` (when asked for): metrics.json's evaluation and report.html.

After each stage its name is added to the checkpoint's ``stages_done`` (one atomic write, with the
mapper state where the stage changed it). ``--resume`` runs the stages that are not done, in
order, from the state the checkpoint holds. A ``replayed`` stage (``mapping``: tracking keeps no
checkpoint, it is cheap and deterministic in offline mode) is re-run, even when done, while a later
pending stage ``needs_replay`` (``outputs`` writes the tracker's trajectory); its mapping messages
already in the checkpoint are skipped, so it rebuilds the tracker's state without touching the
restored map. A run with every stage done is left as it is.

A new stage (structure completion, a mesh) is one more entry in that list: a name and a
method of :class:`~mgslam.pipeline.system.SlamSystem` that writes its outputs, atomically, into the
run folder, reading what earlier stages left there or in memory.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Stage:
    """One step of a run.

    Attributes:
        name: the marker saved in the checkpoint's ``stages_done`` once it finished.
        run: does the work.
        replayed: re-run on resume, even when done, while a later stage that ``needs_replay``
            is pending.
        needs_replay: uses the state that the replayed stages before it rebuild.
    """

    name: str
    run: Callable[[], None]
    replayed: bool = False
    needs_replay: bool = False


def stages_to_run(stages: list[Stage], done: list[str]) -> list[Stage]:
    """The stages a resume runs, in order: those not ``done`` and the ``replayed`` ones that a later
    pending stage needs; empty when every stage is done."""
    needed = [i for i, s in enumerate(stages) if s.name not in done and s.needs_replay]
    last = needed[-1] if needed else -1
    return [s for i, s in enumerate(stages) if s.name not in done or (s.replayed and i < last)]
