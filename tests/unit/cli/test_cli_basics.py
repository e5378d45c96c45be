import subprocess
import sys

from mgslam.cli import main


def test_build_info_command(capsys):
    assert main(["build-info"]) == 0
    assert "simd_baseline" in capsys.readouterr().out


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    assert "usage: mgslam" in capsys.readouterr().out


def test_console_script_runs():
    result = subprocess.run([sys.executable, "-m", "mgslam", "--version"], capture_output=True, text=True)
    assert result.returncode == 0 and "mgslam" in result.stdout
