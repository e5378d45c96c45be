"""``mgslam run DATA``: track, map, evaluate and report one sequence into ``runs/<name>/``."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import shlex
import sys
from collections.abc import Iterator
from pathlib import Path

from mgslam.cli.bag_options import add_bag_arguments, bag_options, topics_line
from mgslam.cli.options import check_at_least, check_seed
from mgslam.cli.view import add_viewer_address_arguments, serve_until_interrupted, viewer_config
from mgslam.config.slam import SLAM_PRESETS, SlamConfig, load_config, slam_preset
from mgslam.errors import ConfigError

logger = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run SLAM on a sequence: trajectory, Gaussian map, metrics and report",
        description="Tracks every frame, maps every keyframe into 3D Gaussians, then evaluates against "
        "ground truth when it exists and writes report.html. Outputs go to --out (default runs/<name>).",
    )
    add_run_arguments(parser)
    parser.add_argument(
        "--reuse-map", type=Path, metavar="RUN_DIR",
        help="localise in the tracking map of a finished run (same camera), then extend it",
    )
    parser.add_argument(
        "--localize-only", action="store_true",
        help="with --reuse-map: track against the saved map only (no new keyframes, no Gaussian map)",
    )
    parser.add_argument(
        "--viewer", action="store_true",
        help="show the map, the current frame and the trajectory live in the web viewer (URL printed)",
    )
    add_viewer_address_arguments(parser, "--viewer-host", "--viewer-port")
    parser.add_argument(
        "--rerun", type=Path, metavar="FILE.rrd",
        help="record frames, tracked points and lines, poses and map snapshots for the rerun viewer "
        "(needs mgslam[rerun])",
    )
    parser.set_defaults(handler=run)


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """Options shared by ``mgslam run`` and ``mgslam demo``."""
    parser.add_argument(
        "data", type=Path,
        help="sequence folder (TUM, Replica, ScanNet, ICL-NUIM, mgslam layout), ROS bag, or "
        "realsense://[SERIAL] (a live camera; with --max-frames)",
    )
    parser.add_argument("--out", type=Path, help="output folder (default: runs/<data folder name>)")
    add_config_arguments(parser)
    parser.add_argument("--mode", choices=("offline", "realtime"), help="override the config's mode")
    parser.add_argument("--no-map", action="store_true", help="tracking only: no Gaussian map")
    parser.add_argument(
        "--no-loop",
        action="store_true",
        help="no loop closure (relocalisation still uses the keyframe database)",
    )
    parser.add_argument("--max-frames", type=int, help="process only the first N frames")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--depth-scale", type=float, help="override the dataset's depth units per metre")
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    parser.add_argument(
        "--overwrite", action="store_true", help="replace the run already in --out (its files are deleted)"
    )
    parser.add_argument("--no-eval", action="store_true", help="skip evaluation and report.html")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_strict_argument(parser)
    add_bag_arguments(parser)


def add_strict_argument(parser: argparse.ArgumentParser) -> None:
    """``--strict``: refuse a sequence whose frames are out of timestamp order or repeat a timestamp."""
    parser.add_argument(
        "--strict",
        action="store_true",
        help="refuse frames listed out of timestamp order or with repeated timestamps "
        "(default: sort them and drop the repeats, with a warning)",
    )


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """``--config`` and ``--preset``, shared by ``mgslam run`` and ``mgslam demo``."""
    parser.add_argument(
        "--config",
        type=Path,
        help="a config.yaml: a previous run's, or a partial one whose keys change the preset it names",
    )
    parser.add_argument(
        "--preset", choices=SLAM_PRESETS, help="named preset (default: the --config file's, else default)"
    )


def config_from_arguments(args: argparse.Namespace) -> SlamConfig:
    """The --config file applied onto its preset, or the --preset alone."""
    if args.config:
        return load_config(args.config, preset=args.preset)
    return slam_preset(args.preset or "default")


def resolve_config(args: argparse.Namespace) -> SlamConfig:
    """The preset or --config file, with the command-line overrides applied (saved with the run)."""
    config = config_from_arguments(args)
    changes = {}
    if args.mode:
        changes["mode"] = args.mode
    if args.no_map:
        changes["mapping_enabled"] = False
    if args.no_loop:
        changes["loop"] = dataclasses.replace(config.loop, enabled=False)
    if args.max_frames is not None:
        changes["max_frames"] = check_at_least(args.max_frames, "--max-frames", 0)
    if args.seed is not None:
        changes["seed"] = check_seed(args.seed)
    if args.depth_scale is not None:
        changes["dataset"] = dataclasses.replace(config.dataset, depth_scale=args.depth_scale)
    return dataclasses.replace(config, **changes) if changes else config


def run(args: argparse.Namespace) -> int:
    from mgslam.datasets import open_sequence
    from mgslam.datasets.realsense import is_realsense_uri
    from mgslam.io.output_folder import check_output_folder
    from mgslam.io.run_dir import RunDirectory
    from mgslam.io.run_lock import RunLock

    if args.resume and args.overwrite:
        raise ConfigError("--resume and --overwrite contradict each other; choose one")
    if args.resume and is_realsense_uri(args.data):
        raise ConfigError(f"{args.data}: a live camera run cannot be resumed (its frames are gone)")
    _check_reuse_arguments(args)
    config = resolve_config(args)
    if args.localize_only:
        config = dataclasses.replace(config, mapping_enabled=False)
    live = _live_viewer_config(args)
    recording = _rerun_path(args)
    sequence = open_sequence(
        args.data, depth_scale=config.dataset.depth_scale, undistort=config.dataset.undistort,
        strict=args.strict, bag=bag_options(args), max_frames=config.max_frames,
    )
    if topics_line(sequence):
        print(topics_line(sequence))
    out = check_output_folder(args.out or Path("runs") / sequence.name)
    saved = _saved_map(args, sequence, out)
    run_dir = RunDirectory(out)
    with RunLock(run_dir.lock):
        prepare_run_folder(run_dir, resume=args.resume, overwrite=args.overwrite)
        with _RunLog(run_dir), _explain_write_failures(run_dir, config, args):
            try:
                return _run_locked(args, config, sequence, run_dir, live, recording, saved)
            except KeyboardInterrupt:
                if saved is not None:
                    hint = "a run that reuses a map cannot be resumed; start it again with --overwrite"
                elif config.mode == "realtime":
                    hint = "a realtime run cannot be resumed; start it again with --overwrite"
                else:
                    hint = f"continue the run with: {resume_command(args, run_dir)}"
                logger.warning("interrupted; %s", hint)
                print(f"mgslam run: interrupted; {hint}", file=sys.stderr)
                raise


def _check_reuse_arguments(args: argparse.Namespace) -> None:
    """``--localize-only`` needs ``--reuse-map``; a run that reuses a map is not resumed."""
    reuse = getattr(args, "reuse_map", None)
    if getattr(args, "localize_only", False) and reuse is None:
        raise ConfigError("--localize-only needs --reuse-map RUN_DIR (the run whose map to track against)")
    if reuse is not None and args.resume:
        raise ConfigError(
            "--reuse-map cannot be combined with --resume; start the run again with --overwrite"
        )


def _saved_map(args: argparse.Namespace, sequence, out: Path):
    """The tracking map of ``--reuse-map`` checked against the sequence's camera, or None."""
    reuse = getattr(args, "reuse_map", None)
    if reuse is None:
        return None
    from mgslam.tracking.map_file import load_tracking_map

    if reuse.resolve() == out.resolve():
        raise ConfigError(f"{out}: --reuse-map and --out name the same folder; write the new run elsewhere")
    saved = load_tracking_map(reuse, sequence.camera)
    print(f"reusing the map of {reuse}: {saved.n_keyframes} keyframes")
    return saved


def _run_locked(
    args: argparse.Namespace,
    config: SlamConfig,
    sequence,
    run_dir,
    live=None,
    recording: Path | None = None,
    saved=None,
) -> int:
    from mgslam.pipeline.system import SlamSystem

    logger.info("run %s on %s (%d frames)", run_dir.root, sequence.path, len(sequence))
    with _live_viewer(live, sequence) as viewers, _rerun_logger(recording, sequence) as recorders:
        observers = viewers + recorders
        system = SlamSystem(
            sequence, config, run_dir, observers=observers, reuse=saved,
            localize_only=getattr(args, "localize_only", False),
        )  # fmt: skip
        evaluate = None if args.no_eval else (lambda: evaluate_and_report(run_dir.root, sequence, config))
        summary = system.run(resume=args.resume, show_progress=not args.no_progress, evaluate=evaluate)
        if not system.stages_run:
            print(f"{run_dir.root}: the run is already complete; nothing to resume")
            return 0
        print(summary.line())
        print(f"outputs in {run_dir.root}")
        if recorders:
            print(f"rerun recording: {recording} (open it with: rerun {shlex.quote(str(recording))})")
        if viewers and sys.stdin.isatty():
            from mgslam.viewer.server import server_url

            url = server_url(viewers[0].server)
            serve_until_interrupted(f"viewer: the run is done; the map stays at {url} until Ctrl-C")
    return 0


def _live_viewer_config(args: argparse.Namespace):
    """The ViewerConfig of ``--viewer`` (checked, and viser found, before anything is read), or None."""
    if not getattr(args, "viewer", False):
        return None
    from mgslam.viewer.server import import_viser

    config = viewer_config(args.viewer_host, args.viewer_port)
    import_viser()
    return config


@contextlib.contextmanager
def _live_viewer(config, sequence) -> Iterator[tuple]:
    """``(LiveViewer,)`` for a ViewerConfig (its URL printed; stopped on exit), ``()`` for None."""
    if config is None:
        yield ()
        return
    from mgslam.viewer.live import LiveViewer
    from mgslam.viewer.server import server_url, start_server

    viewer = LiveViewer(start_server(config, sequence.name), sequence.camera, config)
    print(f"viewer: {server_url(viewer.server)}", flush=True)
    try:
        yield (viewer,)
    finally:
        viewer.close()


def _rerun_path(args: argparse.Namespace) -> Path | None:
    """The ``--rerun`` file (checked, and rerun-sdk found, before anything is read), or None.

    Raises:
        ConfigError: the name does not end in .rrd or names a folder.
        RerunError: rerun-sdk is not installed.
        OutputError: the file's folder cannot be written.
    """
    path = getattr(args, "rerun", None)
    if path is None:
        return None
    from mgslam.io.output_folder import check_output_folder
    from mgslam.viewer.rerun_log import import_rerun

    if path.suffix != ".rrd" or path.is_dir():
        raise ConfigError(f"{path}: --rerun takes the name of an .rrd file to write")
    import_rerun()
    check_output_folder(path.parent, "--rerun's folder")
    return path


@contextlib.contextmanager
def _rerun_logger(path: Path | None, sequence) -> Iterator[tuple]:
    """``(RerunLogger,)`` writing ``path`` (finished on exit, Ctrl-C included), ``()`` for None."""
    if path is None:
        yield ()
        return
    from mgslam.config.rerun_log import RerunConfig
    from mgslam.viewer.rerun_log import RerunLogger

    path.parent.mkdir(parents=True, exist_ok=True)
    recorder = RerunLogger(path, sequence.camera, RerunConfig(), name=sequence.name)
    try:
        yield (recorder,)
    finally:
        recorder.close()


def prepare_run_folder(run_dir, *, resume: bool, overwrite: bool) -> None:
    """Refuses a folder that already holds a run unless ``resume`` (continue it) or ``overwrite``
    (delete its files first); clears what a killed write left behind.

    Raises:
        RunFolderError: the folder holds a run and neither flag is given, or holds foreign files.
    """
    from mgslam.io.run_dir import RunFolderError

    run_dir.remove_temporaries()
    if resume:
        return
    entries = run_dir.entries()
    if overwrite:
        if entries:
            logger.warning("--overwrite: deleting the run in %s", run_dir.root)
            run_dir.clear()
        return
    if entries:
        shown = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
        raise RunFolderError(
            f"{run_dir.root}: not empty ({shown}); continue that run with --resume, replace it with "
            "--overwrite, or choose another --out"
        )


def resume_command(args: argparse.Namespace, run_dir) -> str:
    """The command line that continues this run (``mgslam run DATA --out DIR --resume`` + options)."""
    parts = ["mgslam", "run", shlex.quote(str(args.data)), "--out", shlex.quote(str(run_dir.root))]
    for flag in ("config", "preset", "mode", "max_frames", "seed", "depth_scale"):
        value = getattr(args, flag, None)
        if value is not None and not (flag == "preset" and value == "default"):
            parts += [f"--{flag.replace('_', '-')}", shlex.quote(str(value))]
    if args.no_map:
        parts.append("--no-map")
    if args.no_loop:
        parts.append("--no-loop")
    if args.no_eval:
        parts.append("--no-eval")
    return " ".join([*parts, "--resume"])


def evaluate_and_report(run_root: Path, sequence, config: SlamConfig) -> None:
    """Evaluates the run (ATE, rendering when a map exists), prints the tables, writes report.html."""
    from mgslam.eval.report import write_report
    from mgslam.eval.run_evaluation import evaluate_run, format_run_evaluation

    evaluation = evaluate_run(run_root, sequence, every=config.evaluate_every)
    print(format_run_evaluation(evaluation))
    print(f"report: {write_report(run_root, evaluation, sequence)}")


@contextlib.contextmanager
def _explain_write_failures(run_dir, config: SlamConfig, args: argparse.Namespace) -> Iterator[None]:
    """A write that fails for lack of space or permission ends as one sentence saying what was kept."""
    from mgslam.io.output_folder import write_failure

    try:
        yield
    except OSError as exc:
        outputs = [run_dir.config, run_dir.checkpoint_file, run_dir.tracking_map, run_dir.trajectory]
        outputs += [run_dir.tracking_states]
        outputs += [run_dir.keyframes, run_dir.metrics]
        outputs += [run_dir.map_ply] if config.mapping_enabled else []
        outputs += [] if args.no_eval else [run_dir.report]
        error = write_failure(exc, run_dir.root, outputs, "make room, then continue with --resume")
        if error is None:
            raise
        raise error from exc


class _RunLog:
    """Copies the ``mgslam`` loggers' INFO records into the run's log.txt while the run lasts
    (opened for appending, never through a symbolic link: :meth:`RunDirectory.open_log`).

    The CLI sets the root level to INFO at most (see ``mgslam.cli._configure_logging``).
    """

    def __init__(self, run_dir) -> None:
        self.handler = logging.StreamHandler(run_dir.open_log())
        self.handler.setLevel(logging.INFO)
        self.handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
        self.logger = logging.getLogger("mgslam")

    def __enter__(self) -> None:
        self.logger.addHandler(self.handler)

    def __exit__(self, *exc) -> None:
        self.logger.removeHandler(self.handler)
        self.handler.stream.close()
