"""The viser web server behind both viewers: the optional import, start-up and the printed URL."""

from __future__ import annotations

import logging

from mgslam.config.viewer import ViewerConfig
from mgslam.errors import MgslamError
from mgslam.utils.optional import import_optional, missing_package

logger = logging.getLogger(__name__)

MISSING_VISER = missing_package("the viewer", "viser", "viewer")


class ViewerError(MgslamError):
    """The viewer cannot start: viser is missing or the address cannot be bound."""


def import_viser():
    """The ``viser`` module, or a :class:`ViewerError` saying how to install it."""
    return import_optional("viser", ViewerError, MISSING_VISER)


def start_server(config: ViewerConfig, title: str):
    """A started ``viser.ViserServer`` on ``config.host``; viser takes the next free port when
    ``config.port`` is in use (0: any free port), so read the URL from :func:`server_url`.

    Raises:
        ViewerError: viser is missing or the host cannot be bound.
    """
    viser = import_viser()
    try:
        server = viser.ViserServer(host=config.host, port=config.port, label=title, verbose=False)
    except OSError as exc:
        raise ViewerError(f"the viewer cannot listen on {config.host}:{config.port} ({exc})") from exc
    server.gui.configure_theme(control_layout="floating", control_width="medium", show_share_button=False)
    return server


def server_url(server) -> str:
    """The page's address, ``http://HOST:PORT/`` (for a bind to every interface, 0.0.0.0, open it
    with this machine's name instead)."""
    return f"http://{server.get_host()}:{server.get_port()}/"
