// The one nanobind module, mgslam._core. Each domain registers its functions from its own file.
#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/map.h>
#include <omp.h>

#include <map>
#include <string>

namespace nb = nanobind;

void bind_pointcloud(nb::module_& m);
void bind_optim(nb::module_& m);
void bind_raster(nb::module_& m);
void bind_synth(nb::module_& m);
void bind_features(nb::module_& m);
void bind_pose_graph(nb::module_& m);
namespace mgslam::raster { std::string simd_path(); }

static std::map<std::string, std::string> build_info() {
  std::map<std::string, std::string> info;
  info["simd_baseline"] = MGSLAM_SIMD_BASELINE;
#ifdef __AVX512F__
  info["avx512_compiled"] = "yes";
#else
  info["avx512_compiled"] = "no";
#endif
  info["openmp"] = std::to_string(_OPENMP);
  info["omp_max_threads"] = std::to_string(omp_get_max_threads());
  info["compiler"] = __VERSION__;
  info["raster_simd"] = mgslam::raster::simd_path();
  return info;
}

NB_MODULE(_core, m) {
  m.doc() = "mgslam native core: float32 arrays in, caller-allocated arrays out, no torch headers.";
  m.def("build_info", &build_info, "What was compiled in: SIMD baseline, OpenMP, compiler.");
  m.def("set_num_threads", [](int n) { omp_set_num_threads(n); }, "Sets the OpenMP thread count.");
  m.def("get_num_threads", []() { return omp_get_max_threads(); });
  bind_pointcloud(m);
  bind_optim(m);
  bind_raster(m);
  bind_synth(m);
  bind_features(m);
  bind_pose_graph(m);
}
