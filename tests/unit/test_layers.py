"""The DESIGN.md layer contract, checked by import-linter on every test run."""

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def test_import_contracts_hold():
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.fail(f"{exe} (import-linter) is not installed; run `make setup`")
    result = subprocess.run([exe, "--no-cache"], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_only_ops_imports_the_native_core():
    """DESIGN.md: mgslam.ops is the only importer of mgslam._core."""
    import ast

    offenders = []
    for path in (REPO / "src" / "mgslam").rglob("*.py"):
        if "ops" in path.relative_to(REPO / "src" / "mgslam").parts[:1]:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [f"{node.module}.{a.name}" for a in node.names]
            offenders += [f"{path}: {n}" for n in names if "_core" in n.split(".")]
    assert not offenders, offenders
