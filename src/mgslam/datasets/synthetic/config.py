"""Configuration of the synthetic scene generator: one frozen, documented dataclass per part."""

from __future__ import annotations

from dataclasses import dataclass, field

from mgslam.config import check, doc_field

#: Largest synthetic image side (an 8192² frame already takes gigabytes of ray-casting buffers).
MAX_SIDE_PX = 8192


@dataclass(frozen=True)
class DepthNoiseConfig:
    """Kinect-like depth noise applied to the rendered depth when noise is enabled."""

    sigma_base_m: float = doc_field(0.0012, "constant part of the Gaussian depth noise sigma (m)")
    sigma_quad_per_m: float = doc_field(
        0.0019, "quadratic part: sigma = sigma_base_m + sigma_quad_per_m * (z - sigma_offset_m)^2"
    )
    sigma_offset_m: float = doc_field(0.4, "depth at which the quadratic term vanishes (m)")
    disparity_subpixel: float = doc_field(
        0.125, "disparity quantisation step in pixels (Kinect: 1/8); 0 disables quantisation"
    )
    baseline_m: float = doc_field(0.075, "projector-camera baseline used for disparity quantisation (m)")
    min_depth_m: float = doc_field(0.3, "depth below this is invalid (0)")
    max_depth_m: float = doc_field(6.0, "depth beyond this is invalid (0)")
    edge_rel_jump: float = doc_field(
        0.03, "a relative depth jump above this to a 4-neighbour is a depth edge"
    )
    edge_dropout: float = doc_field(0.8, "probability that a pixel on a depth edge becomes invalid")

    def __post_init__(self) -> None:
        name = type(self).__name__
        check(self.sigma_base_m >= 0 and self.sigma_quad_per_m >= 0, name, "sigma_*", "must be >= 0")
        check(self.disparity_subpixel >= 0, name, "disparity_subpixel", "must be >= 0")
        check(self.baseline_m > 0, name, "baseline_m", "must be > 0")
        check(0 <= self.min_depth_m < self.max_depth_m, name, "max_depth_m", "must exceed min_depth_m >= 0")
        check(self.edge_rel_jump > 0, name, "edge_rel_jump", "must be > 0")
        check(0 <= self.edge_dropout <= 1, name, "edge_dropout", "must lie in [0, 1]")


@dataclass(frozen=True)
class SynthConfig:
    """What to synthesise and how; the resolved config is saved as ``scene/config.yaml``."""

    preset: str = doc_field(
        "room",
        "scene preset: room, textureless, partial, loop, multiroom, two_rooms_same_layout, bare, "
        "bare_fast (harder textureless)",
    )
    seed: int = doc_field(0, "seed of every random choice (layout, textures, path, noise)")
    frames: int | None = doc_field(None, "number of trajectory frames; None = the preset's default")
    width: int = doc_field(640, "image width in pixels")
    height: int = doc_field(480, "image height in pixels")
    focal_px_at_640: float = doc_field(525.0, "focal length for a 640 px wide image; scales with width")
    first_frames: int | None = doc_field(
        None, "write only the first N frames of the planned trajectory (same path and speed); None = all"
    )
    fps: float = doc_field(30.0, "frame rate that sets the timestamps (s = index / fps)")
    noise: bool = doc_field(True, "apply the Kinect-like depth noise to the trajectory frames")
    depth_noise: DepthNoiseConfig = field(
        default_factory=DepthNoiseConfig, metadata={"doc": "depth noise model"}
    )
    depth_scale: float = doc_field(5000.0, "depth PNG units per metre (TUM convention)")
    heldout_views: int = doc_field(8, "number of held-out views off the trajectory (noise-free)")
    topdown_views: int = doc_field(
        4, "held-out views looking straight down at floor the trajectory did not observe (heldout_topdown/)"
    )
    texture_size_px: int = doc_field(1024, "side of each procedural texture (power of two)")
    shadows: bool = doc_field(True, "cast shadow rays towards the lights")
    blur_sigma_px: float = doc_field(
        0.6, "Gaussian blur of the colour images (a lens is never perfectly sharp)"
    )
    write_threads: int = doc_field(2, "threads encoding and writing the PNGs while frames render; 0 = inline")
    png_compression: int = doc_field(1, "PNG compression level 0..9 (1 = fast)")

    def __post_init__(self) -> None:
        name = type(self).__name__
        check(self.frames is None or self.frames >= 2, name, "frames", "must be >= 2 (or None)")
        check(
            16 <= self.width <= MAX_SIDE_PX and 16 <= self.height <= MAX_SIDE_PX,
            name,
            "width/height",
            f"must be 16..{MAX_SIDE_PX} pixels, got {self.width}x{self.height}",
        )
        check(
            self.first_frames is None or self.first_frames >= 2,
            name,
            "first_frames",
            "must be >= 2 (or None)",
        )
        check(self.focal_px_at_640 > 0, name, "focal_px_at_640", "must be > 0")
        check(self.fps > 0, name, "fps", "must be > 0")
        check(self.blur_sigma_px >= 0, name, "blur_sigma_px", "must be >= 0")
        check(self.depth_scale > 0, name, "depth_scale", "must be > 0")
        check(self.heldout_views >= 0, name, "heldout_views", "must be >= 0")
        check(self.topdown_views >= 0, name, "topdown_views", "must be >= 0")
        size = self.texture_size_px
        check(size >= 64 and size & (size - 1) == 0, name, "texture_size_px", "must be a power of two >= 64")
        check(self.write_threads >= 0, name, "write_threads", "must be >= 0")
        check(0 <= self.png_compression <= 9, name, "png_compression", "must lie in 0..9")
