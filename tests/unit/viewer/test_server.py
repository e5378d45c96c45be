"""The viewer's optional dependency and address: one clear sentence when viser is missing."""

import sys

import pytest

from mgslam.cli import main
from mgslam.config.viewer import ViewerConfig
from mgslam.errors import ConfigError


def test_missing_viser_is_one_sentence_with_the_fix(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "viser", None)  # import viser raises ImportError
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "mgslam view: error: the viewer needs the optional package viser; install it with: " \
                  "pip install 'mgslam[viewer]'"
    assert main(["run", str(tmp_path), "--viewer"]) == 2
    assert "pip install 'mgslam[viewer]'" in capsys.readouterr().err


def test_port_rules():
    with pytest.raises(ConfigError, match="port"):
        ViewerConfig(port=70000)
    assert ViewerConfig(port=0).port == 0 and ViewerConfig().host == "127.0.0.1"


def test_server_binds_localhost_and_reports_its_port():
    pytest.importorskip("viser")
    from mgslam.viewer.server import server_url, start_server

    server = start_server(ViewerConfig(port=0), "test")
    try:
        url = server_url(server)
        assert url.startswith("http://127.0.0.1:") and int(url.rsplit(":", 1)[1].strip("/")) > 0
    finally:
        server.stop()
