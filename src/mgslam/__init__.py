"""mgslam: RGB-D SLAM with a 3D Gaussian Splatting map and Manhattan-world structure completion."""

import os

# Tracking, Gaussian mapping and OpenCV's feature threads share two cores. OpenMP threads that
# spin while they wait for work (libgomp's default) take the core from the other stage: idle
# threads must sleep. This only works when mgslam is imported before torch (the CLI is); set
# OMP_WAIT_POLICY yourself otherwise. Measured in benchmarks/threads.py.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"
