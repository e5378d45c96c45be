"""The structure-completion stage of a run: reads the run folder, writes the completed map.

Used after mapping by ``mgslam run`` (a failure is a warning in log.txt; the other outputs stay)
and by ``mgslam complete RUN_DIR`` (a failure is an error, and nothing in the folder changes:
every check happens before the first write).
"""

from __future__ import annotations

import dataclasses
import logging
import time

from mgslam.config.structure import StructureConfig
from mgslam.errors import MgslamError
from mgslam.io.line_landmarks import read_line_landmarks
from mgslam.io.ply_gaussians import read_gaussian_ply, write_gaussian_ply
from mgslam.io.run_dir import RunDirectory
from mgslam.io.structure_file import write_structure
from mgslam.io.trajectory import read_tum_trajectory
from mgslam.structure import CompletionResult, complete_structure

logger = logging.getLogger(__name__)


def complete_run(
    run_dir: RunDirectory, config: StructureConfig, *, use_labels: bool = True
) -> CompletionResult:
    """Completes ``run_dir``'s map: writes ``map_completed.ply``, ``structure.json`` and metrics.

    Raises:
        MgslamError: a missing or bad input file, no lines, no floor (nothing is written then).
    """
    start = time.perf_counter()
    gaussians = read_gaussian_ply(run_dir.map_ply)
    lines = read_line_landmarks(run_dir.lines)
    _, world_from_cam = read_tum_trajectory(run_dir.trajectory)
    result = complete_structure(gaussians, lines, world_from_cam, config, use_labels=use_labels)
    wall_s = time.perf_counter() - start
    write_gaussian_ply(run_dir.map_completed_ply, result.gaussians)
    write_structure(run_dir.structure_json, result.calibration)
    run_dir.write_run_metrics(
        {
            "structure": {
                "n_added": result.n_added,
                "added_by_surface": {s.plane.kind: len(s.new_xy) for s in result.surfaces},
                "axes_source": result.calibration.axes_source,
                "planes": [dataclasses.asdict(p) for p in result.calibration.planes],
                "timings_s": result.timings_s,
                "wall_s": wall_s,
                "colour_method": config.colour_method,
            }
        }
    )
    logger.info("structure completion: %d Gaussians added in %.1f s", result.n_added, wall_s)
    return result


def complete_run_or_warn(run_dir: RunDirectory, config: StructureConfig) -> CompletionResult | None:
    """:func:`complete_run` inside ``mgslam run``: a failure is logged as a warning, not raised."""
    if not config.enabled:
        return None
    try:
        return complete_run(run_dir, config)
    except MgslamError as exc:
        logger.warning("structure completion skipped: %s", exc)
    except Exception:  # a bug in the optional last stage must not cost the user the finished run
        logger.warning("structure completion failed; the run's other outputs are complete", exc_info=True)
    return None
