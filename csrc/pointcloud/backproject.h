// Depth back-projection to a camera-frame point cloud with normals.
#pragma once
#include <cstdint>

namespace mgslam {

// Back-projects a depth image (H x W, metres, 0 = invalid) through a pinhole camera.
//   points_in_cam: H x W x 3, written; invalid pixels get (0, 0, 0).
//   normals_in_cam: H x W x 3, written; unit normals from central differences of the
//     back-projected neighbours, oriented towards the camera (n . p < 0); (0, 0, 0) where a
//     neighbour is invalid or the depth jump to it exceeds max_rel_jump * depth.
//   Returns the number of valid points.
int64_t backproject_depth(const float* depth_m, int64_t height, int64_t width, float fx, float fy,
                          float cx, float cy, float max_rel_jump, float* points_in_cam,
                          float* normals_in_cam);

}  // namespace mgslam
