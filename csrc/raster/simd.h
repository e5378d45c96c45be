// Lane vectors for the raster kernels: GCC vector extensions compiled twice, for AVX2 (the
// x86-64-v3 baseline, W = 8) and for AVX-512 with 512-bit vectors (W = 16), chosen at run time.
//
// Masks are 0/1 floats made by `cond ? a : b` right at a float comparison and combined by exact
// arithmetic; GCC lowers other vector selects (a product of two compare-made masks, integer-valued
// float compares) to scalar code, which tests/native/test_raster_simd.py guards against.
#pragma once
#include <cstdint>
#include <cstring>

#define MGSLAM_INLINE inline __attribute__((always_inline))
#if defined(__x86_64__)
#define MGSLAM_TARGET_AVX512 \
  __attribute__((target("avx512f,avx512vl,avx512bw,avx512dq,avx512cd,prefer-vector-width=512")))
#endif

// The vector helpers are always inlined, so the ABI of passing wide vectors never applies.
#pragma GCC diagnostic ignored "-Wpsabi"

namespace mgslam::raster {

// True when the kernels take the AVX-512 path (CPU support, unless force_simd_path says otherwise).
bool use_avx512();

template <int W>
struct Lanes {
  typedef float F __attribute__((vector_size(W * sizeof(float))));
  typedef int32_t I __attribute__((vector_size(W * sizeof(int32_t))));
};

template <typename F>
MGSLAM_INLINE F vload(const float* p) {
  F v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
template <typename F>
MGSLAM_INLINE void vstore(float* p, const F& v) {
  std::memcpy(p, &v, sizeof v);
}
template <typename F>
MGSLAM_INLINE F splat(float x) {
  return F{} + x;
}

// Sum of the lanes by halving (a fixed tree: the same order on every call).
template <int W>
MGSLAM_INLINE float hsum(typename Lanes<W>::F v) {
  if constexpr (W == 4) {
    return (v[0] + v[2]) + (v[1] + v[3]);
  } else {
    using H = typename Lanes<W / 2>::F;
    H lo, hi;
    std::memcpy(&lo, &v, sizeof lo);
    std::memcpy(&hi, reinterpret_cast<const char*>(&v) + sizeof lo, sizeof hi);
    return hsum<W / 2>(lo + hi);
  }
}

// exp(x) (Cephes expf: range reduction by ln 2, degree-5 polynomial, ~1 ulp). n = round(x / ln 2)
// uses the 1.5 * 2^23 rounding trick. Inputs below -87 give ~1e-38; with ClampHigh, inputs above 88
// give ~1.6e38 (without it they must be <= 88: the raster exponents are <= 0).
template <int W, bool ClampHigh = false>
MGSLAM_INLINE typename Lanes<W>::F vexp(typename Lanes<W>::F x) {
  using F = typename Lanes<W>::F;
  using I = typename Lanes<W>::I;
  const F round = splat<F>(12582912.0f);
  x = x > -87.0f ? x : splat<F>(-87.0f);
  if constexpr (ClampHigh) x = x < 88.0f ? x : splat<F>(88.0f);
  const F fn = (x * 1.44269504088896341f + round) - round;
  F r = x - fn * 0.693359375f;
  r = r - fn * -2.12194440e-4f;
  F p = splat<F>(1.9875691500e-4f);
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  const F y = p * r * r + r + 1.0f;
  const I bits = (__builtin_convertvector(fn, I) + 127) << 23;
  return y * (F)bits;
}

// sqrt per lane (a lane loop GCC turns into one packed vsqrtps).
template <int W>
MGSLAM_INLINE typename Lanes<W>::F vsqrt(typename Lanes<W>::F x) {
  float lanes[W];
  std::memcpy(lanes, &x, sizeof lanes);
  for (float& l : lanes) l = __builtin_sqrtf(l);
  std::memcpy(&x, lanes, sizeof lanes);
  return x;
}

// floor(x) for |x| < 2^22 (std::floor does not vectorise without -fno-trapping-math).
template <int W>
MGSLAM_INLINE typename Lanes<W>::F vfloor(typename Lanes<W>::F x) {
  using F = typename Lanes<W>::F;
  const F round = splat<F>(12582912.0f);
  const F n = (x + round) - round;
  return n > x ? n - 1.0f : n;
}

}  // namespace mgslam::raster
