"""The tile kernels compile to packed SIMD: objdump of csrc/raster/rasterize.cc built as the core is.

gcc's "loop vectorized" notes can refer to another loop, so this checks the instructions of the
OpenMP tile-loop bodies themselves: the vectorised exp (a packed float->int conversion) and the
backward's packed division must be there, at 512 bits in the AVX-512 clones and 256 in the AVX2 ones,
with no scalar float compares left in the forward lane kernel or the projection.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FLAGS = ["-O3", "-march=x86-64-v3", "-fopenmp", "-fno-math-errno", "-std=c++17", "-fPIC"]


def _functions(asm: str) -> dict[str, str]:
    bodies, name = {}, None
    for line in asm.splitlines():
        match = re.match(r"^[0-9a-f]+ <(.*)>:$", line)
        if match:
            name = match.group(1)
            bodies[name] = ""
        elif name is not None:
            bodies[name] += line + "\n"
    return bodies


@pytest.mark.slow
@pytest.mark.skipif(not (shutil.which("g++") and shutil.which("objdump")), reason="needs g++ and objdump")
def test_tile_kernels_are_packed_simd(tmp_path):
    bodies = {}
    for source in ("rasterize", "project"):
        obj = tmp_path / f"{source}.o"
        src = REPO / "csrc" / "raster" / f"{source}.cc"
        subprocess.run(["g++", *FLAGS, f"-I{REPO / 'csrc'}", "-c", str(src), "-o", str(obj)], check=True)
        asm = subprocess.run(
            ["objdump", "-d", "-C", "--no-show-raw-insn", str(obj)], capture_output=True, text=True
        )
        bodies |= _functions(asm.stdout)

    def body(isa: str, backward: bool) -> str:
        key = f"tile_loop_{isa}<{'true' if backward else 'false'}>"
        found = [text for name, text in bodies.items() if key in name and "_omp_fn" in name]
        assert found, f"no OpenMP body for {key}"
        return found[0]

    for isa, reg in (("avx512", "zmm"), ("avx2", "ymm")):
        forward, backward = body(isa, False), body(isa, True)
        assert re.search(rf"vcvttps2dq %{reg}", forward), f"{isa} forward exp is not packed"
        assert re.search(rf"vcvttps2dq %{reg}", backward), f"{isa} backward exp is not packed"
        assert re.search(rf"vdivps .*%{reg}", backward), f"{isa} backward division is not packed"
        assert "vcomiss" not in forward, f"{isa} forward has scalar float compares"
        project = next(
            text for name, text in bodies.items() if f"project_{isa}(" in name and "_omp_fn" in name
        )
        assert re.search(rf"vsqrtps .*%{reg}", project), f"{isa} projection is not packed"
        assert "comiss" not in project, f"{isa} projection has scalar float compares"
