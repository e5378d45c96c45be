"""Plain data types shared by every layer: :class:`Camera` and :class:`Frame`.

Conventions (DESIGN.md "Names"): OpenCV camera frame (x right, y down, z forward); depth float32
metres with 0 = invalid; images uint8 RGB H×W×3; ``world_from_cam`` 4×4 float64, metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Semantic class ids used by the synthetic scenes and the structure-completion stage.
SEMANTIC_CLASSES: dict[str, int] = {"unknown": 0, "floor": 1, "ceiling": 2, "wall": 3, "object": 4}


@dataclass(frozen=True)
class Camera:
    """A pinhole camera with optional OpenCV distortion.

    Attributes:
        fx, fy: focal lengths in pixels.
        cx, cy: principal point in pixels (pixel centres at integer coordinates).
        width, height: image size in pixels.
        distortion: OpenCV coefficients ``(k1, k2, p1, p2[, k3[, ...]])`` of the colour camera, or
            ``None`` for an ideal pinhole.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (self.fx > 0 and self.fy > 0):
            raise ValueError(f"Camera focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        if not (self.width > 0 and self.height > 0):
            raise ValueError(f"Camera size must be positive, got {self.width}x{self.height}")
        if self.distortion is not None and not any(abs(c) > 0 for c in self.distortion):
            object.__setattr__(self, "distortion", None)

    @property
    def K(self) -> np.ndarray:
        """3×3 float64 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def pixel_rays(self, step: int = 1) -> np.ndarray:
        """(H/step)×(W/step)×3 float32 ray directions ``((u - cx)/fx, (v - cy)/fy, 1)`` of every
        ``step``-th pixel (camera frame, unit z: a ray times a z-depth is the 3D point)."""
        v, u = np.mgrid[0 : self.height : step, 0 : self.width : step].astype(np.float32)
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], axis=-1)

    def scaled(self, factor: float) -> Camera:
        """The camera of an image resized by ``factor`` (0.5 halves width and height)."""
        return Camera(
            fx=self.fx * factor,
            fy=self.fy * factor,
            cx=(self.cx + 0.5) * factor - 0.5,
            cy=(self.cy + 0.5) * factor - 0.5,
            width=round(self.width * factor),
            height=round(self.height * factor),
            distortion=None,
        )

    def to_dict(self) -> dict:
        """``{fx, fy, cx, cy, width, height, distortion}`` as plain JSON-able values (the
        intrinsics.json fields; distortion as five zeros for a pinhole)."""
        return {
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "width": self.width,
            "height": self.height,
            "distortion": list(self.distortion or (0.0,) * 5),
        }

    def undistorted(self) -> Camera:
        """The same camera without distortion (what undistorted images are seen through)."""
        return Camera(self.fx, self.fy, self.cx, self.cy, self.width, self.height, None)


@dataclass
class Frame:
    """One RGB-D measurement.

    Attributes:
        index: position in its sequence, 0-based.
        timestamp: seconds.
        rgb: H×W×3 uint8, RGB order.
        depth: H×W float32 metres, 0 = invalid; registered to ``rgb``.
        world_from_cam: ground-truth 4×4 float64 camera-to-world transform, or ``None``.
        semantics: H×W uint8 class ids (:data:`SEMANTIC_CLASSES`), or ``None``.
    """

    index: int
    timestamp: float
    rgb: np.ndarray
    depth: np.ndarray
    world_from_cam: np.ndarray | None = None
    semantics: np.ndarray | None = None
    extras: dict = field(default_factory=dict)

    @property
    def height(self) -> int:
        return int(self.rgb.shape[0])

    @property
    def width(self) -> int:
        return int(self.rgb.shape[1])
