// Bindings of csrc/optim: pose optimisation, local bundle adjustment, block linearisation.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <cmath>
#include <string>
#include <vector>

#include "optim/depth_term.h"
#include "optim/problem.h"
#include "optim/projection_search.h"

namespace nb = nanobind;
using namespace mgslam;
using namespace mgslam::optim;

namespace {

template <int D>
using CArr = nb::ndarray<const double, nb::ndim<D>, nb::c_contig, nb::device::cpu>;
template <int D>
using Arr = nb::ndarray<double, nb::ndim<D>, nb::c_contig, nb::device::cpu>;
using Flags = nb::ndarray<uint8_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using CFlags = nb::ndarray<const uint8_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Index = nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using CInt = nb::ndarray<const int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Int = nb::ndarray<int32_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Desc = nb::ndarray<const uint8_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using CFloat2 = nb::ndarray<const float, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using CFloat1 = nb::ndarray<const float, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using CFloat3 = nb::ndarray<const float, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
using CFloat4 = nb::ndarray<const float, nb::ndim<4>, nb::c_contig, nb::device::cpu>;
using CPoses = nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu>;

void require(bool ok, const char* what) {
  if (!ok) throw nb::value_error(what);
}

void read_pose(const double* m, Mat3& R, Vec3& t) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = m[4 * r + c];
    t(r) = m[4 * r + 3];
  }
}

void write_pose(const Mat3& R, const Vec3& t, double* m) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m[4 * r + c] = R(r, c);
    m[4 * r + 3] = t(r);
  }
  m[12] = m[13] = m[14] = 0.0;
  m[15] = 1.0;
}

bool row_finite(const double* p, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(p[i])) return false;
  return true;
}

nb::dict stats_dict(const OptimStats& st) {
  nb::dict d;
  d["iterations"] = st.iterations;
  d["initial_cost"] = st.initial_cost;
  d["final_cost"] = st.final_cost;
  d["n_inliers"] = st.n_inliers;
  d["n_outliers"] = st.n_outliers;
  d["min_eigenvalue"] = st.min_eigenvalue;
  d["depth_inliers"] = st.depth_inliers;
  d["depth_points"] = st.depth_points;
  return d;
}

// Checks the dense-term arrays and wraps them (no copies; the poses are read into R, t).
DepthTerm make_depth_term(const DepthSettings& cfg, CFloat2 points, CFloat2 normals, CFloat1 sigma, CInt level,
                          CFloat4 vertex,
                          CFloat4 normal, CFloat3 target_sigma, CPoses kf_from_world, CArr<1> intrinsics) {
  const int64_t n = points.shape(0), k = vertex.shape(0);
  require(points.shape(1) == 3 && normals.shape(0) == n && normals.shape(1) == 3 && sigma.shape(0) == n &&
              level.shape(0) == n,
          "depth term: source points and normals N x 3 with N sigmas and N levels");
  require(vertex.shape(3) == 3 && normal.shape(0) == k && normal.shape(1) == vertex.shape(1) &&
              normal.shape(2) == vertex.shape(2) && normal.shape(3) == 3 && target_sigma.shape(0) == k &&
              target_sigma.shape(1) == vertex.shape(1) && target_sigma.shape(2) == vertex.shape(2),
          "depth term: target vertex and normal maps K x H x W x 3, sigma K x H x W");
  require(kf_from_world.shape(0) == k && kf_from_world.shape(1) == 4 && kf_from_world.shape(2) == 4,
          "depth term: one 4 x 4 kf_from_world per target");
  require(intrinsics.shape(0) == 4, "depth term: target intrinsics are (fx, fy, cx, cy)");
  for (int64_t i = 0; i < n; ++i)
    require(level(i) >= 0 && level(i) < 16, "depth term: source levels must lie in 0 .. 15");
  DepthTerm d;
  d.cfg = cfg;
  d.src = DepthSources{n, points.data(), normals.data(), sigma.data(), level.data()};
  d.tgt.n = k;
  d.tgt.height = vertex.shape(1);
  d.tgt.width = vertex.shape(2);
  d.tgt.fx = intrinsics(0);
  d.tgt.fy = intrinsics(1);
  d.tgt.cx = intrinsics(2);
  d.tgt.cy = intrinsics(3);
  d.tgt.vertex = vertex.data();
  d.tgt.normal = normal.data();
  d.tgt.sigma = target_sigma.data();
  d.tgt.R.resize(k);
  d.tgt.t.resize(k);
  for (int64_t i = 0; i < k; ++i) read_pose(kf_from_world.data() + 16 * i, d.tgt.R[i], d.tgt.t[i]);
  return d;
}

// Appends a point's reprojection block and, when its stereo coordinate u_r >= 0, its depth block.
void add_point_blocks(std::vector<Block>& blocks, int32_t cam, int32_t lm, const double* obs, double info,
                      int32_t owner) {
  if (!(info > 0.0)) return;
  blocks.push_back(Block{BlockKind::kPoint, cam, lm, lm, obs, info, owner});
  if (obs[2] >= 0.0) blocks.push_back(Block{BlockKind::kPointDepth, cam, lm, lm, obs, info, owner});
}

// Appends the blocks of the line observations: a 2D block where the 2D row is finite, a 3D block
// where the 3D row is finite. lm_of_line(i) gives the landmark index of endpoint P (Q = P + 1).
template <typename LmOf, typename CamOf>
void add_line_blocks(std::vector<Block>& blocks, int64_t n, const double* obs2d, const double* info2d,
                     const double* obs3d, const double* info3d, int owner0, LmOf lm_of, CamOf cam_of) {
  for (int64_t i = 0; i < n; ++i) {
    const int lm = lm_of(i);
    const int cam = cam_of(i);
    if (row_finite(obs2d + 3 * i, 3) && info2d[i] > 0.0)
      blocks.push_back(Block{BlockKind::kLine2D, cam, lm, lm + 1, obs2d + 3 * i, info2d[i],
                             static_cast<int32_t>(owner0 + i)});
    if (row_finite(obs3d + 6 * i, 6) && info3d[i] > 0.0)
      blocks.push_back(Block{BlockKind::kLine3D, cam, lm, lm + 1, obs3d + 6 * i, info3d[i],
                             static_cast<int32_t>(owner0 + i)});
  }
}

}  // namespace

void bind_optim(nb::module_& m) {
  nb::class_<Settings>(m, "OptimSettings", "Settings of pose optimisation and local BA (see csrc/optim/problem.h).")
      .def(nb::init<>())
      .def_prop_rw(
          "fx", [](const Settings& s) { return s.k.fx; }, [](Settings& s, double v) { s.k.fx = v; })
      .def_prop_rw(
          "fy", [](const Settings& s) { return s.k.fy; }, [](Settings& s, double v) { s.k.fy = v; })
      .def_prop_rw(
          "cx", [](const Settings& s) { return s.k.cx; }, [](Settings& s, double v) { s.k.cx = v; })
      .def_prop_rw(
          "cy", [](const Settings& s) { return s.k.cy; }, [](Settings& s, double v) { s.k.cy = v; })
      .def_prop_rw(
          "bf", [](const Settings& s) { return s.k.bf; }, [](Settings& s, double v) { s.k.bf = v; })
      .def_rw("beta", &Settings::beta)
      .def_rw("chi2_mono", &Settings::chi2_mono)
      .def_rw("chi2_depth", &Settings::chi2_depth)
      .def_rw("chi2_line", &Settings::chi2_line)
      .def_rw("min_depth_m", &Settings::min_depth_m)
      .def_rw("rounds", &Settings::rounds)
      .def_rw("iterations", &Settings::iterations)
      .def_rw("robust_rounds", &Settings::robust_rounds)
      .def_rw("num_threads", &Settings::num_threads);

  nb::class_<DepthSettings>(m, "DepthSettings", "Settings of the dense point-to-plane term (csrc/optim/depth_term.h).")
      .def(nb::init<>())
      .def_rw("weight", &DepthSettings::weight)
      .def_rw("gate_m", &DepthSettings::gate_m)
      .def_rw("huber_delta", &DepthSettings::huber_delta)
      .def_rw("normal_cos", &DepthSettings::normal_cos)
      .def_rw("coarse_rounds", &DepthSettings::coarse_rounds)
      .def_rw("num_threads", &DepthSettings::num_threads);

  m.def(
      "depth_residuals",
      [](const DepthSettings& cfg, CArr<2> cam_from_world, CFloat2 points, CFloat2 normals, CFloat1 sigma, CInt level,
         CFloat4 vertex, CFloat4 normal, CFloat3 target_sigma, CPoses kf_from_world, CArr<1> intrinsics, double gate_m, Arr<1> residual,
         Arr<1> info, Arr<2> jacobian, Int target, Flags inlier) {
        const DepthTerm d =
            make_depth_term(cfg, points, normals, sigma, level, vertex, normal, target_sigma, kf_from_world, intrinsics);
        const int64_t n = d.src.n;
        require(cam_from_world.shape(0) == 4 && cam_from_world.shape(1) == 4, "depth_residuals: cam_from_world 4x4");
        require(residual.shape(0) == n && info.shape(0) == n && jacobian.shape(0) == n && jacobian.shape(1) == 6 &&
                    target.shape(0) == n && inlier.shape(0) == n,
                "depth_residuals: outputs N, N, N x 6, N, N");
        Mat3 R;
        Vec3 t;
        read_pose(cam_from_world.data(), R, t);
        const Mat3 Rt = R.transpose();
        DepthEval e;
        for (int64_t i = 0; i < n; ++i) {
          eval_depth_point(d, i, R, Rt, t, gate_m, e);
          residual(i) = e.r;
          info(i) = e.info;
          for (int c = 0; c < 6; ++c) jacobian(i, c) = e.J(c);
          target(i) = e.associated ? e.target : -1;
          inlier(i) = e.inlier;
        }
      },
      nb::arg("settings"), nb::arg("cam_from_world"), nb::arg("points"), nb::arg("normals"), nb::arg("sigma"),
      nb::arg("level"),
      nb::arg("vertex"), nb::arg("normal"), nb::arg("target_sigma"), nb::arg("kf_from_world"),
      nb::arg("intrinsics"), nb::arg("gate_m"), nb::arg("residual"), nb::arg("info"), nb::arg("jacobian"),
      nb::arg("target"), nb::arg("inlier"),
      "Point-to-plane residuals of every source point at one pose (tests; see mgslam.ops.optim).");

  m.def(
      "optimize_pose",
      [](const Settings& s, Arr<2> cam_from_world, CArr<2> points_in_world, CArr<2> point_obs, CArr<1> point_info,
         Flags point_inlier, CArr<2> lines_in_world, CArr<2> line_obs_2d, CArr<1> line_info_2d, CArr<2> line_obs_3d,
         CArr<1> line_info_3d, Flags line_inlier, const DepthSettings& depth_cfg, CFloat2 depth_points,
         CFloat2 depth_normals, CFloat1 depth_sigma, CInt depth_level, CFloat4 target_vertex, CFloat4 target_normal, CFloat3 target_sigma,
         CPoses kf_from_world, CArr<1> target_intrinsics, CArr<2> prior_cam_from_world, CArr<2> prior_info) {
        const int64_t n = points_in_world.shape(0), l = lines_in_world.shape(0);
        require(cam_from_world.shape(0) == 4 && cam_from_world.shape(1) == 4, "optimize_pose: cam_from_world must be 4x4");
        PosePrior prior;
        prior.enabled = prior_cam_from_world.shape(0) > 0;
        if (prior.enabled) {
          require(prior_cam_from_world.shape(0) == 4 && prior_cam_from_world.shape(1) == 4 &&
                      prior_info.shape(0) == 6 && prior_info.shape(1) == 6,
                  "optimize_pose: the pose prior must be 4x4 with a 6x6 information (or both empty)");
          read_pose(prior_cam_from_world.data(), prior.R, prior.t);
          for (int a = 0; a < 6; ++a)
            for (int b = 0; b < 6; ++b) prior.info(a, b) = prior_info(a, b);
        }
        require(points_in_world.shape(1) == 3 && point_obs.shape(0) == n && point_obs.shape(1) == 3 &&
                    point_info.shape(0) == n && point_inlier.shape(0) == n,
                "optimize_pose: point arrays must be N x 3, N x 3 (u, v, u_r), N, N");
        require(lines_in_world.shape(1) == 6 && line_obs_2d.shape(0) == l && line_obs_2d.shape(1) == 3 &&
                    line_info_2d.shape(0) == l && line_obs_3d.shape(0) == l && line_obs_3d.shape(1) == 6 &&
                    line_info_3d.shape(0) == l && line_inlier.shape(0) == l,
                "optimize_pose: line arrays must be M x 6, M x 3, M, M x 6, M, M");
        const DepthTerm depth = make_depth_term(depth_cfg, depth_points, depth_normals, depth_sigma, depth_level,
                                                target_vertex,
                                                target_normal, target_sigma, kf_from_world, target_intrinsics);
        nb::gil_scoped_release release;
        std::vector<Vec3> lms(n + 2 * l);
        for (int64_t i = 0; i < n; ++i) lms[i] = Vec3(points_in_world.data() + 3 * i);
        for (int64_t i = 0; i < 2 * l; ++i) lms[n + i] = Vec3(lines_in_world.data() + 3 * i);
        std::vector<Block> blocks;
        blocks.reserve(2 * n + 2 * l);
        for (int64_t i = 0; i < n; ++i)
          add_point_blocks(blocks, 0, static_cast<int32_t>(i), point_obs.data() + 3 * i, point_info(i),
                           static_cast<int32_t>(i));
        add_line_blocks(
            blocks, l, line_obs_2d.data(), line_info_2d.data(), line_obs_3d.data(), line_info_3d.data(),
            static_cast<int>(n), [n](int64_t i) { return static_cast<int>(n + 2 * i); }, [](int64_t) { return 0; });
        std::vector<uint8_t> owners(n + l);
        for (int64_t i = 0; i < n; ++i) owners[i] = point_inlier(i);
        for (int64_t i = 0; i < l; ++i) owners[n + i] = line_inlier(i);
        Mat3 R;
        Vec3 t;
        read_pose(cam_from_world.data(), R, t);
        const OptimStats st =
            optimize_pose(s, blocks, lms.data(), R, t, static_cast<int>(n + l), owners.data(), &depth, &prior);
        write_pose(R, t, cam_from_world.data());
        for (int64_t i = 0; i < n; ++i) point_inlier(i) = owners[i];
        for (int64_t i = 0; i < l; ++i) line_inlier(i) = owners[n + i];
        nb::gil_scoped_acquire acquire;
        return stats_dict(st);
      },
      nb::arg("settings"), nb::arg("cam_from_world"), nb::arg("points_in_world"), nb::arg("point_obs"),
      nb::arg("point_info"), nb::arg("point_inlier"), nb::arg("lines_in_world"), nb::arg("line_obs_2d"),
      nb::arg("line_info_2d"), nb::arg("line_obs_3d"), nb::arg("line_info_3d"), nb::arg("line_inlier"),
      nb::arg("depth_settings"), nb::arg("depth_points"), nb::arg("depth_normals"), nb::arg("depth_sigma"),
      nb::arg("depth_level"),
      nb::arg("target_vertex"), nb::arg("target_normal"), nb::arg("target_sigma"), nb::arg("kf_from_world"),
      nb::arg("target_intrinsics"), nb::arg("prior_cam_from_world"), nb::arg("prior_info"),
      "Pose-only LM (float64 arrays; the dense depth term float32, empty = off; the pose prior 4x4 and "
      "6x6, empty = off; see "
      "mgslam.ops.optim.optimize_pose). Writes cam_from_world and the inlier flags in place; returns a dict "
      "of statistics.");

  m.def(
      "local_bundle_adjustment",
      [](const Settings& s, nb::ndarray<double, nb::ndim<3>, nb::c_contig, nb::device::cpu> cams_from_world,
         CFlags fixed, Arr<2> points_in_world, Arr<2> lines_in_world, Index point_obs_index, CArr<2> point_obs,
         CArr<1> point_info, Flags point_inlier, Index line_obs_index, CArr<2> line_obs_2d, CArr<1> line_info_2d,
         CArr<2> line_obs_3d, CArr<1> line_info_3d, Flags line_inlier) {
        const int64_t k = cams_from_world.shape(0), n = points_in_world.shape(0), l = lines_in_world.shape(0);
        const int64_t po = point_obs_index.shape(0), lo = line_obs_index.shape(0);
        require(cams_from_world.shape(1) == 4 && cams_from_world.shape(2) == 4 && fixed.shape(0) == k,
                "local_bundle_adjustment: poses must be K x 4 x 4 with K fixed flags");
        require(points_in_world.shape(1) == 3 && lines_in_world.shape(1) == 6,
                "local_bundle_adjustment: points N x 3, lines L x 6");
        require(point_obs_index.shape(1) == 2 && point_obs.shape(0) == po && point_obs.shape(1) == 3 &&
                    point_info.shape(0) == po && point_inlier.shape(0) == po,
                "local_bundle_adjustment: point observations P x 2 (cam, point), P x 3, P, P");
        require(line_obs_index.shape(1) == 2 && line_obs_2d.shape(0) == lo && line_obs_2d.shape(1) == 3 &&
                    line_info_2d.shape(0) == lo && line_obs_3d.shape(0) == lo && line_obs_3d.shape(1) == 6 &&
                    line_info_3d.shape(0) == lo && line_inlier.shape(0) == lo,
                "local_bundle_adjustment: line observations Q x 2 (cam, line), Q x 3, Q, Q x 6, Q, Q");
        const int32_t* pidx = point_obs_index.data();
        const int32_t* lidx = line_obs_index.data();
        for (int64_t i = 0; i < po; ++i)
          require(pidx[2 * i] >= 0 && pidx[2 * i] < k && pidx[2 * i + 1] >= 0 && pidx[2 * i + 1] < n,
                  "local_bundle_adjustment: a point observation indexes a missing pose or point");
        for (int64_t i = 0; i < lo; ++i)
          require(lidx[2 * i] >= 0 && lidx[2 * i] < k && lidx[2 * i + 1] >= 0 && lidx[2 * i + 1] < l,
                  "local_bundle_adjustment: a line observation indexes a missing pose or line");
        nb::gil_scoped_release release;
        std::vector<Vec3> lms(n + 2 * l);
        for (int64_t i = 0; i < n; ++i) lms[i] = Vec3(points_in_world.data() + 3 * i);
        for (int64_t i = 0; i < 2 * l; ++i) lms[n + i] = Vec3(lines_in_world.data() + 3 * i);
        std::vector<Block> blocks;
        blocks.reserve(2 * po + 2 * lo);
        for (int64_t i = 0; i < po; ++i)
          add_point_blocks(blocks, pidx[2 * i], pidx[2 * i + 1], point_obs.data() + 3 * i, point_info(i),
                           static_cast<int32_t>(i));
        add_line_blocks(
            blocks, lo, line_obs_2d.data(), line_info_2d.data(), line_obs_3d.data(), line_info_3d.data(),
            static_cast<int>(po), [&](int64_t i) { return static_cast<int>(n + 2 * lidx[2 * i + 1]); },
            [&](int64_t i) { return lidx[2 * i]; });
        std::vector<uint8_t> owners(po + lo);
        for (int64_t i = 0; i < po; ++i) owners[i] = point_inlier(i);
        for (int64_t i = 0; i < lo; ++i) owners[po + i] = line_inlier(i);
        std::vector<Mat3> R(k);
        std::vector<Vec3> t(k);
        for (int64_t i = 0; i < k; ++i) read_pose(cams_from_world.data() + 16 * i, R[i], t[i]);
        const OptimStats st =
            local_bundle_adjustment(s, blocks, static_cast<int>(k), R.data(), t.data(), fixed.data(),
                                    static_cast<int>(n + 2 * l), lms.data(), static_cast<int>(po + lo), owners.data());
        for (int64_t i = 0; i < k; ++i) write_pose(R[i], t[i], cams_from_world.data() + 16 * i);
        for (int64_t i = 0; i < n; ++i)
          for (int c = 0; c < 3; ++c) points_in_world.data()[3 * i + c] = lms[i](c);
        for (int64_t i = 0; i < 2 * l; ++i)
          for (int c = 0; c < 3; ++c) lines_in_world.data()[3 * i + c] = lms[n + i](c);
        for (int64_t i = 0; i < po; ++i) point_inlier(i) = owners[i];
        for (int64_t i = 0; i < lo; ++i) line_inlier(i) = owners[po + i];
        nb::gil_scoped_acquire acquire;
        return stats_dict(st);
      },
      nb::arg("settings"), nb::arg("cams_from_world"), nb::arg("fixed"), nb::arg("points_in_world"),
      nb::arg("lines_in_world"), nb::arg("point_obs_index"), nb::arg("point_obs"), nb::arg("point_info"),
      nb::arg("point_inlier"), nb::arg("line_obs_index"), nb::arg("line_obs_2d"), nb::arg("line_info_2d"),
      nb::arg("line_obs_3d"), nb::arg("line_info_3d"), nb::arg("line_inlier"),
      "Local BA (see mgslam.ops.optim.local_bundle_adjustment); updates poses, points, lines and flags in place.");

  m.def(
      "linearize_block",
      [](const Settings& s, int kind, CArr<2> cam_from_world, CArr<1> x0_in_world, CArr<1> x1_in_world, CArr<1> obs,
         double info, bool robust, Arr<1> residual, Arr<2> j_pose, Arr<2> j_landmark) {
        require(kind >= 0 && kind <= 3,
                "linearize_block: kind is 0 (point), 1 (line 2D), 2 (line 3D) or 3 (point stereo coordinate)");
        require(obs.shape(0) == (kind == 2 ? 6u : 3u), "linearize_block: obs has 3 (point, line 2D) or 6 values");
        require(residual.shape(0) == 3 && j_pose.shape(0) == 3 && j_pose.shape(1) == 6 && j_landmark.shape(0) == 3 &&
                    j_landmark.shape(1) == 3,
                "linearize_block: outputs are 3, 3 x 6, 3 x 3");
        Vec3 lms[2] = {Vec3(x0_in_world.data()), Vec3(x1_in_world.data())};
        const Block b{static_cast<BlockKind>(kind), 0, 0, 1, obs.data(), info, 0};
        Mat3 R;
        Vec3 t;
        read_pose(cam_from_world.data(), R, t);
        Linearized lin;
        linearize_block(s, b, R, t, lms, robust, true, lin);
        for (int r = 0; r < 3; ++r) {
          residual(r) = lin.ev.e[r];
          for (int c = 0; c < 6; ++c) j_pose(r, c) = lin.J_pose(r, c);
          for (int c = 0; c < 3; ++c) j_landmark(r, c) = lin.J_lm(r, c);
        }
        nb::dict d;
        d["dim"] = lin.ev.dim;
        d["valid"] = lin.ev.valid;
        d["chi2"] = lin.ev.chi2;
        d["weight_info"] = lin.w_info;
        d["cost"] = lin.cost;
        return d;
      },
      nb::arg("settings"), nb::arg("kind"), nb::arg("cam_from_world"), nb::arg("x0_in_world"),
      nb::arg("x1_in_world"), nb::arg("obs"), nb::arg("info"), nb::arg("robust"), nb::arg("residual"),
      nb::arg("j_pose"), nb::arg("j_landmark"),
      "One residual block with its analytic Jacobians (tests): row r of j_landmark is with respect to "
      "x0 for points and line row 0, x1 for line row 1.");

  m.def(
      "search_by_projection",
      [](CArr<2> cam_from_world, double fx, double fy, double cx, double cy, int width, int height,
         CArr<2> points_in_world, Desc landmark_desc, CInt landmark_octave, CFloat2 keypoints_px, CInt keypoint_octave,
         Desc keypoint_desc, CFloat1 scale_factors, double radius_px, int octave_window, int max_hamming,
         double ratio, Int match, Int distance) {
        const int64_t n = points_in_world.shape(0), k = keypoints_px.shape(0);
        require(cam_from_world.shape(0) == 4 && cam_from_world.shape(1) == 4, "search_by_projection: pose must be 4x4");
        require(points_in_world.shape(1) == 3 && landmark_desc.shape(0) == n && landmark_desc.shape(1) == 32 &&
                    landmark_octave.shape(0) == n && match.shape(0) == n && distance.shape(0) == n,
                "search_by_projection: landmarks N x 3, descriptors N x 32, octaves N, outputs N");
        require(keypoints_px.shape(1) == 2 && keypoint_octave.shape(0) == k && keypoint_desc.shape(0) == k &&
                    keypoint_desc.shape(1) == 32,
                "search_by_projection: keypoints K x 2, octaves K, descriptors K x 32");
        require(width > 0 && height > 0 && width <= (1 << 16) && height <= (1 << 16),
                "search_by_projection: image width and height must be in [1, 65536]");
        require(std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy),
                "search_by_projection: intrinsics must be finite");
        require(std::isfinite(radius_px) && radius_px >= 0.0, "search_by_projection: radius_px must be finite and >= 0");
        require(std::isfinite(ratio) && ratio > 0.0, "search_by_projection: ratio must be finite and > 0");
        require(octave_window >= 0, "search_by_projection: octave_window must be >= 0");
        for (size_t i = 0; i < scale_factors.shape(0); ++i)
          require(std::isfinite(scale_factors.data()[i]) && scale_factors.data()[i] > 0.0f,
                  "search_by_projection: scale_factors must be finite and > 0");
        const ProjectionSearchParams p{fx, fy, cx, cy, width, height, radius_px, octave_window, max_hamming, ratio};
        nb::gil_scoped_release release;
        return search_by_projection(p, cam_from_world.data(), n, points_in_world.data(), landmark_desc.data(),
                                    landmark_octave.data(), k, keypoints_px.data(), keypoint_octave.data(),
                                    keypoint_desc.data(), static_cast<int>(scale_factors.shape(0)),
                                    scale_factors.data(), match.data(), distance.data());
      },
      nb::arg("cam_from_world"), nb::arg("fx"), nb::arg("fy"), nb::arg("cx"), nb::arg("cy"), nb::arg("width"),
      nb::arg("height"), nb::arg("points_in_world"), nb::arg("landmark_desc"), nb::arg("landmark_octave"),
      nb::arg("keypoints_px"), nb::arg("keypoint_octave"), nb::arg("keypoint_desc"), nb::arg("scale_factors"),
      nb::arg("radius_px"), nb::arg("octave_window"), nb::arg("max_hamming"), nb::arg("ratio"), nb::arg("match"),
      nb::arg("distance"),
      "Projection-guided ORB search (see mgslam.ops.optim.search_by_projection); writes match / distance per "
      "landmark, returns the match count.");
}
