"""``mgslam view PATH``: a run folder, map.ply, map_completed.ply or mesh.ply in the web viewer."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from mgslam.config.viewer import ViewerConfig
from mgslam.errors import ConfigError

#: Seconds ``--screenshot`` waits for the page to draw the scene.
SCREENSHOT_TIMEOUT_S = 120.0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "view",
        help="show a run (Gaussian map, trajectory, keyframes, mesh) or a PLY file in the web viewer",
        description="Serves an interactive 3D page (viser): the Gaussian map drawn as splats in the "
        "browser, the trajectory, the keyframe frusta with their images, the Gaussians added by structure "
        "completion (magenta) and the mesh, with a time slider over the keyframes. The URL is printed; "
        "Ctrl-C stops it.",
    )
    parser.add_argument("path", type=Path, metavar="PATH", help="run folder, or a map/mesh .ply file")
    parser.add_argument(
        "--data", type=Path,
        help="the dataset folder the run was made on (default: the one metrics.json names)",
    )
    add_viewer_address_arguments(parser, "--host", "--port")
    parser.add_argument(
        "--screenshot",
        nargs="?",
        const="",
        metavar="PNG",
        help="save what a headless chromium shows and exit (default: RUN_DIR/viewer.png, which report.html "
        "then shows)",
    )
    parser.set_defaults(handler=run)


def add_viewer_address_arguments(parser: argparse.ArgumentParser, host_flag: str, port_flag: str) -> None:
    """The viewer's bind address and port flags (``mgslam view --host``, ``mgslam run --viewer-host``)."""
    defaults = ViewerConfig()
    parser.add_argument(
        host_flag, default=defaults.host, metavar="HOST",
        help=f"address the viewer binds to (default {defaults.host}; 0.0.0.0 for every interface)",
    )
    parser.add_argument(
        port_flag, type=int, default=defaults.port, metavar="PORT",
        help=f"viewer port (default {defaults.port}; the next free one when taken; 0: any free port)",
    )


def viewer_config(host: str, port: int) -> ViewerConfig:
    """The viewer's settings with the command line's address.

    Raises:
        ConfigError: the port is outside 0..65535.
    """
    if not 0 <= port <= 65535:
        raise ConfigError(f"the viewer port must be in 0..65535, got {port}")
    return ViewerConfig(host=host, port=port)


def run(args: argparse.Namespace) -> int:
    from mgslam.io.run_dir import RunDirectory
    from mgslam.viewer.run_view import show_run
    from mgslam.viewer.scene_files import load_scene
    from mgslam.viewer.server import import_viser, server_url, start_server

    import_viser()  # say what is missing before reading anything
    config = viewer_config(args.host, args.port)
    target = None
    if args.screenshot is not None:
        if args.screenshot:
            target = Path(args.screenshot)
        elif args.path.is_dir():
            target = RunDirectory(args.path, create=False).viewer_png
        else:
            raise ConfigError(f"{args.path}: is not a run folder; give --screenshot a PNG path")
    scene = load_scene(args.path, data=args.data, image_width_px=config.image_width_px)
    server = start_server(config, scene.name)
    try:
        show_run(server, scene, config)
        url = server_url(server)
        for note in scene.notes:
            print(f"note: {note}")
        if target is not None:
            return _screenshot(url, target)
        serve_until_interrupted(f"viewer: {url}  (Ctrl-C to stop)")
        return 0
    finally:
        server.stop()


def serve_until_interrupted(message: str) -> None:
    """Prints ``message`` and keeps the process (and its viewer threads) alive until Ctrl-C."""
    print(message, flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        print("viewer stopped")


def _screenshot(url: str, target: Path) -> int:
    from mgslam.utils.atomic import atomic_write_bytes
    from mgslam.viewer.browser import capture_page

    print(f"viewer: {url}  (taking a screenshot)", flush=True)
    capture = capture_page(url, timeout_s=SCREENSHOT_TIMEOUT_S, settle_s=1.0)
    atomic_write_bytes(target, capture.png)
    print(
        f"screenshot: {target} (page loaded in {capture.load_s:.1f} s, scene drawn after "
        f"{capture.drawn_s:.1f} s, {100 * capture.drawn_fraction:.0f}% of the pixels)"
    )
    return 0
