// Bindings of csrc/optim/pose_graph: SE(3) pose-graph optimisation and its edge residual.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <vector>

#include "optim/pose_graph.h"

namespace nb = nanobind;
using namespace mgslam;
using namespace mgslam::pose_graph;

namespace {

using CPoses = nb::ndarray<const double, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
using Poses = nb::ndarray<double, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
using CMat = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Mat = nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Vec = nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using CFlags = nb::ndarray<const uint8_t, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using CEdges = nb::ndarray<const int32_t, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

Pose read(const double* m) {
  Pose T;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.R(r, c) = m[4 * r + c];
    T.t(r) = m[4 * r + 3];
  }
  return T;
}

void write(const Pose& T, double* m) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m[4 * r + c] = T.R(r, c);
    m[4 * r + 3] = T.t(r);
  }
  m[12] = m[13] = m[14] = 0.0;
  m[15] = 1.0;
}

void require(bool ok, const char* what) {
  if (!ok) throw nb::value_error(what);
}

}  // namespace

void bind_pose_graph(nb::module_& m) {
  m.def(
      "optimize_pose_graph",
      [](Poses world_from_cam, CFlags fixed, CEdges edges, CPoses i_from_j, CPoses information, int iterations,
         double initial_lambda, double function_tolerance, double step_tolerance) {
        const int64_t n = world_from_cam.shape(0), k = edges.shape(0);
        require(world_from_cam.shape(1) == 4 && world_from_cam.shape(2) == 4 && fixed.shape(0) == n,
                "optimize_pose_graph: poses must be N x 4 x 4 with N fixed flags");
        require(edges.shape(1) == 2 && i_from_j.shape(0) == k && i_from_j.shape(1) == 4 && i_from_j.shape(2) == 4 &&
                    information.shape(0) == k && information.shape(1) == 6 && information.shape(2) == 6,
                "optimize_pose_graph: edges E x 2, measurements E x 4 x 4, information E x 6 x 6");
        bool any_fixed = false;
        for (int64_t i = 0; i < n; ++i) any_fixed |= fixed(i) != 0;
        require(any_fixed || n == 0, "optimize_pose_graph: at least one node must be fixed (the gauge)");
        for (int64_t e = 0; e < k; ++e)
          require(edges(e, 0) >= 0 && edges(e, 0) < n && edges(e, 1) >= 0 && edges(e, 1) < n &&
                      edges(e, 0) != edges(e, 1),
                  "optimize_pose_graph: an edge joins a missing node or a node to itself");
        Settings s;
        s.iterations = iterations;
        s.initial_lambda = initial_lambda;
        s.function_tolerance = function_tolerance;
        s.step_tolerance = step_tolerance;
        Stats st;
        {
          nb::gil_scoped_release release;
          std::vector<Pose> poses(n), z(k);
          for (int64_t i = 0; i < n; ++i) poses[i] = read(world_from_cam.data() + 16 * i);
          for (int64_t e = 0; e < k; ++e) z[e] = read(i_from_j.data() + 16 * e);
          st = optimize(s, n, poses.data(), fixed.data(), k, edges.data(), z.data(), information.data());
          for (int64_t i = 0; i < n; ++i) write(poses[i], world_from_cam.data() + 16 * i);
        }
        nb::dict d;
        d["iterations"] = st.iterations;
        d["initial_cost"] = st.initial_cost;
        d["final_cost"] = st.final_cost;
        d["converged"] = st.converged;
        return d;
      },
      nb::arg("world_from_cam"), nb::arg("fixed"), nb::arg("edges"), nb::arg("i_from_j"), nb::arg("information"),
      nb::arg("iterations"), nb::arg("initial_lambda"), nb::arg("function_tolerance"), nb::arg("step_tolerance"),
      "SE(3) pose-graph LM (float64; see mgslam.ops.pose_graph); updates world_from_cam in place and returns "
      "a dict of statistics.");

  m.def(
      "pose_graph_edge",
      [](CMat world_from_i, CMat world_from_j, CMat i_from_j, Vec residual, Mat j_i, Mat j_j) {
        require(world_from_i.shape(0) == 4 && world_from_i.shape(1) == 4 && world_from_j.shape(0) == 4 &&
                    world_from_j.shape(1) == 4 && i_from_j.shape(0) == 4 && i_from_j.shape(1) == 4,
                "pose_graph_edge: poses are 4 x 4");
        require(residual.shape(0) == 6 && j_i.shape(0) == 6 && j_i.shape(1) == 6 && j_j.shape(0) == 6 &&
                    j_j.shape(1) == 6,
                "pose_graph_edge: outputs are 6, 6 x 6, 6 x 6");
        Vec6 e;
        Mat6 Ji, Jj;
        edge_residual(read(world_from_i.data()), read(world_from_j.data()), read(i_from_j.data()), e, &Ji, &Jj);
        for (int r = 0; r < 6; ++r) {
          residual(r) = e(r);
          for (int c = 0; c < 6; ++c) {
            j_i(r, c) = Ji(r, c);
            j_j(r, c) = Jj(r, c);
          }
        }
      },
      nb::arg("world_from_i"), nb::arg("world_from_j"), nb::arg("i_from_j"), nb::arg("residual"), nb::arg("j_i"),
      nb::arg("j_j"),
      "Residual log(Z^-1 T_i^-1 T_j) of one edge and its Jacobians with respect to right perturbations of "
      "T_i and T_j, written into caller-allocated arrays.");
}
