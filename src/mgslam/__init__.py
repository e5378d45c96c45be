"""mgslam: RGB-D SLAM with a 3D Gaussian Splatting map and Manhattan-world structure completion."""

__version__ = "0.1.0"
