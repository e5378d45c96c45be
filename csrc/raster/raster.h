// Differentiable 3D Gaussian Splatting rasteriser for the CPU (3DGS semantics, 16x16 tiles).
//
// Three op families, one file each, forward and backward together:
//   project.cc    3D Gaussians -> screen means, conics, depths, radii (EWA splatting) and back.
//   bin.cc        tile rectangles, depth sort, per-tile Gaussian lists.
//   rasterize.cc  front-to-back alpha blending of C channels per tile, and its reverse traversal.
// All arrays are contiguous row-major float32 / int32 / int64 owned by the caller. Conventions:
// pixel centres at integer coordinates; conic (A, B, C) means d^T S^-1 d = A dx^2 + 2 B dx dy + C dy^2.
// Every op is deterministic: per-Gaussian sums are reduced in a fixed order, independent of the
// OpenMP schedule, so results are bitwise identical across runs.
#pragma once
#include <cstdint>
#include <string>

namespace mgslam::raster {

constexpr int kTile = 16;            // tile side, pixels
constexpr int kTilePixels = kTile * kTile;
constexpr float kEps2d = 0.3f;       // low-pass dilation of the 2D covariance, px^2
constexpr float kSigmaExtent = 3.0f; // screen radius in standard deviations
constexpr float kAlphaMin = 1.0f / 255.0f;
constexpr float kAlphaMax = 0.99f;
constexpr float kTransmittanceMin = 1e-4f;

struct Intrinsics {
  float fx, fy, cx, cy;
  int width, height;
};

inline int tiles_x(const Intrinsics& k) { return (k.width + kTile - 1) / kTile; }
inline int tiles_y(const Intrinsics& k) { return (k.height + kTile - 1) / kTile; }

// ---- project.cc -------------------------------------------------------------------------------
// means N x 3 (world, m), log_scales N x 3, quats_xyzw N x 4 (unnormalised), cam_from_world 4 x 4.
// Writes means2d N x 2 (px), conics N x 3, depths N (camera z, m), radii N (px, 0 = culled: behind
// near_m, degenerate, or no tile touched); culled rows of the float outputs are 0.
void project_forward(int64_t n, const float* means, const float* log_scales, const float* quats_xyzw,
                     const float* cam_from_world, const Intrinsics& k, float near_m, float* means2d,
                     float* conics, float* depths, int32_t* radii);

// Chain rule of project_forward: given dL/dmeans2d, dL/dconics, dL/ddepths, writes dL/dmeans,
// dL/dlog_scales, dL/dquats_xyzw (zero rows for culled Gaussians) and dL/dcam_from_world (4 x 4,
// last row 0), the latter summed in fixed-size chunks in index order.
void project_backward(int64_t n, const float* means, const float* log_scales, const float* quats_xyzw,
                      const float* cam_from_world, const Intrinsics& k, const int32_t* radii,
                      const float* grad_means2d, const float* grad_conics, const float* grad_depths,
                      float* grad_means, float* grad_log_scales, float* grad_quats, float* grad_view);

// ---- bin.cc -----------------------------------------------------------------------------------
// Tile rectangle [x0, y0, x1, y1) of each Gaussian (rects N x 4): the tiles of its radius square
// (the 3DGS rule), shrunk to those its alpha >= 1/255 ellipse can reach (an exact saving: the
// others would only see skipped fragments). row_extent N: half height of that ellipse in pixels.
// pair_base N + 1: exclusive prefix sum of rectangle areas. Returns the number of (tile, Gaussian)
// pairs.
int64_t bin_count(int64_t n, const float* means2d, const float* conics, const float* opacities,
                  const int32_t* radii, const Intrinsics& k, int32_t* rects, float* row_extent,
                  int64_t* pair_base);

// Per-tile lists in increasing depth (ties by index): tile_offsets n_tiles + 1, tile_gaussians P.
// pair_slots P: for each list entry, its Gaussian-major pair index (pair_base[g] + tile within the
// rectangle, row-major), used to reduce gradients in a fixed order.
void bin_fill(int64_t n, const float* depths, const int32_t* rects, const int64_t* pair_base,
              const Intrinsics& k, int64_t* tile_offsets, int32_t* tile_gaussians, int32_t* pair_slots);

// ---- rasterize.cc -----------------------------------------------------------------------------
// The output of bin_count + bin_fill, read by both rasterize passes.
struct TileLists {
  const int64_t* tile_offsets;    // n_tiles + 1
  const int32_t* tile_gaussians;  // n_pairs
  const int32_t* pair_slots;      // n_pairs
  const int64_t* pair_base;       // N + 1
  int64_t n_pairs;
};

// Blends channels N x C front to back. Writes image H x W x C (background weighted by the final
// transmittance), transmittance H x W, n_contrib H x W (contributing Gaussians) and last H x W (list
// position of the last contributor, -1 if none). Returns the number of Gaussian-pixel evaluations.
int64_t rasterize_forward(int64_t n, const float* means2d, const float* conics, const float* opacities,
                          const float* channels, int n_channels, const float* background,
                          const float* row_extent, const Intrinsics& k, const TileLists& lists,
                          float* image, float* transmittance, int32_t* n_contrib, int32_t* last);

// Reverse traversal from the final transmittance. grad_image H x W x C, grad_transmittance H x W.
// Writes dL/dmeans2d N x 2, dL/dconics N x 3, dL/dopacities N, dL/dchannels N x C.
// Returns the number of Gaussian-pixel evaluations.
int64_t rasterize_backward(int64_t n, const float* means2d, const float* conics, const float* opacities,
                           const float* channels, int n_channels, const float* background,
                           const float* row_extent, const Intrinsics& k, const TileLists& lists,
                           const float* transmittance, const int32_t* last, const float* grad_image,
                           const float* grad_transmittance, float* grad_means2d, float* grad_conics,
                           float* grad_opacities, float* grad_channels);

// Which SIMD path the tile kernels take on this CPU ("avx512" or "avx2"), and forcing one for
// benchmarks ("" = automatic).
std::string simd_path();
void force_simd_path(const std::string& path);

}  // namespace mgslam::raster
