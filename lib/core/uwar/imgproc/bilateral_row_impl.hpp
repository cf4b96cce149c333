// The row kernel of the bilateral filter, compiled once per instruction set: in
// bilateral.cpp with the baseline universal intrinsics (4 lanes), in bilateral_avx2.cpp
// (8 lanes) and bilateral_avx512.cpp (16 lanes). All build with -ffp-contract=off: every
// fused multiply-add below is written out, none is left to the compiler.
// Before including: opencv2/core/hal/intrin.hpp, and
//   UWAR_BILATERAL_OPENCV_LANES  the float lanes of the OpenCV code whose order is mirrored
//                                (its SSE2 baseline: 4; its AVX2 code: 8)
//   UWAR_BILATERAL_FMA           1 where that OpenCV code fuses (AVX2 with FMA3), else 0
#pragma once

#include <cstdlib>

#if defined(__SSE2__)
#include <immintrin.h>
#endif
#include <opencv2/core/cvdef.h>

#include "uwar/imgproc/bilateral_row.hpp"

namespace uwar::imgproc::bilateral_detail {
namespace {

// sum + v * w, fused or not as OpenCV's code is.
inline float mul_add(float v, float w, float sum) {
#if UWAR_BILATERAL_FMA
  return _mm_cvtss_f32(_mm_fmadd_ss(_mm_set_ss(v), _mm_set_ss(w), _mm_set_ss(sum)));
#else
  return sum + v * w;
#endif
}

inline uint8_t round_to_byte(float q) {
#if defined(__SSE2__)
  return (uint8_t) _mm_cvtss_si32(_mm_set_ss(q));  // cvRound (to nearest even), not an ODR-shared inline
#else
  return (uint8_t) cvRound(q);
#endif
}

// OpenCV sums a pixel's window in window order k = 0 .. taps-1: wsum += w, sum += val * w
// with w = space_weight[k] * color_weight[|val - centre|], both in float. Columns covered by
// its vector loop (all but the last width % lanes) get sum = v_muladd(val, w, sum), fused on
// AVX2; its tail columns take the offsets four at a time and add each four's lane sum
// ((a0 + a2) + (a1 + a3), v_reduce_sum) to wsum and sum, then the last taps % 4 one by one.
// Then sum / wsum, rounded to nearest even. Here the vector columns keep their sums in
// registers across all offsets instead of in a row buffer: the same operations per pixel
// in the same order, so the register width does not matter, only where OpenCV's vector
// columns end. Lut: the colour weights of |difference| vectors, exactly color_weight[d].
template <class Lut>
inline void filter_row_impl(const Row &row, const Lut &lut) {
  const int W = row.width, taps = row.taps;
  const uint8_t *const *nb = row.neighbour;
  const float *sw = row.space_weight, *cw = row.color_weight;
  const int vec_end = W - W % UWAR_BILATERAL_OPENCV_LANES;  // OpenCV's vector columns end here
  int j = 0;
#if CV_SIMD
  constexpr int N = cv::v_float32::nlanes;
  // Two vectors per block: with more, AVX2's 16 registers no longer hold the accumulators,
  // centres and the gathers' masks (spills measured 10% slower).
  for (; j + 2 * N <= vec_end; j += 2 * N) {
    const uint8_t *c = row.centre + j;
    const cv::v_int32 c0 = cv::v_reinterpret_as_s32(cv::vx_load_expand_q(c));
    const cv::v_int32 c1 = cv::v_reinterpret_as_s32(cv::vx_load_expand_q(c + N));
    cv::v_float32 ws0 = cv::vx_setzero_f32(), ws1 = ws0, s0 = ws0, s1 = ws0;
    for (int k = 0; k < taps; ++k) {
      const uint8_t *p = nb[k] + j;
      const cv::v_float32 kw = cv::vx_setall_f32(sw[k]);
      const cv::v_int32 v0 = cv::v_reinterpret_as_s32(cv::vx_load_expand_q(p));
      const cv::v_int32 v1 = cv::v_reinterpret_as_s32(cv::vx_load_expand_q(p + N));
      cv::v_float32 w0, w1;
      lut.pair(cv::v_reinterpret_as_s32(cv::v_abs(v0 - c0)), cv::v_reinterpret_as_s32(cv::v_abs(v1 - c1)), w0, w1);
      w0 = kw * w0;
      w1 = kw * w1;
      ws0 = ws0 + w0;
      ws1 = ws1 + w1;
      s0 = cv::v_muladd(cv::v_cvt_f32(v0), w0, s0);
      s1 = cv::v_muladd(cv::v_cvt_f32(v1), w1, s1);
    }
    // Division and rounding (to nearest even) are exact IEEE operations: any width gives
    // OpenCV's bytes.
    cv::v_pack_u_store(row.out + j, cv::v_pack(cv::v_round(s0 / ws0), cv::v_round(s1 / ws1)));
  }
  for (; j + N <= vec_end; j += N) {
    const cv::v_int32 c0 = cv::v_reinterpret_as_s32(cv::vx_load_expand_q(row.centre + j));
    cv::v_float32 ws0 = cv::vx_setzero_f32(), s0 = ws0;
    for (int k = 0; k < taps; ++k) {
      const cv::v_int32 v0 = cv::v_reinterpret_as_s32(cv::vx_load_expand_q(nb[k] + j));
      const cv::v_float32 w0 = cv::vx_setall_f32(sw[k]) * lut.one(cv::v_reinterpret_as_s32(cv::v_abs(v0 - c0)));
      ws0 = ws0 + w0;
      s0 = cv::v_muladd(cv::v_cvt_f32(v0), w0, s0);
    }
    int CV_DECL_ALIGNED(CV_SIMD_WIDTH) q[N];
    cv::v_store_aligned(q, cv::v_round(s0 / ws0));
    for (int t = 0; t < N; ++t) row.out[j + t] = (uint8_t) q[t];
  }
#endif
  // Vector columns left over when our registers are wider than OpenCV's (at most one
  // OpenCV vector): its per-lane operations, one pixel at a time.
  for (; j < vec_end; ++j) {
    const int c = row.centre[j];
    float wsum = 0.f, sum = 0.f;
    for (int k = 0; k < taps; ++k) {
      const int v = nb[k][j];
      const float w = sw[k] * cw[std::abs(v - c)];
      wsum += w;
      sum = mul_add((float) v, w, sum);
    }
    row.out[j] = round_to_byte(sum / wsum);
  }
  // OpenCV's tail columns, in its order.
  for (; j < W; ++j) {
    const int c = row.centre[j];
    float wsum = 0.f, sum = 0.f;
    int k = 0;
    for (; k + 4 <= taps; k += 4) {
      float w[4], p[4];
      for (int t = 0; t < 4; ++t) {
        const int v = nb[k + t][j];
        w[t] = sw[k + t] * cw[std::abs(v - c)];
        p[t] = (float) v * w[t];  // a separate multiply there (v_float32x4 operator*)
      }
      wsum += (w[0] + w[2]) + (w[1] + w[3]);
      sum += (p[0] + p[2]) + (p[1] + p[3]);
    }
    for (; k < taps; ++k) {  // scalar C++ there: GCC fused it in the AVX2 build (disassembly)
      const int v = nb[k][j];
      const float w = sw[k] * cw[std::abs(v - c)];
      wsum += w;
      sum = mul_add((float) v, w, sum);
    }
    row.out[j] = round_to_byte(sum / wsum);
  }
}


#if CV_SIMD
// The table through gathers (cv::v_lut), as OpenCV reads it.
struct GatherLut {
  const float *cw;
  cv::v_float32 one(const cv::v_int32 &d) const { return cv::v_lut(cw, d); }
  void pair(const cv::v_int32 &d0, const cv::v_int32 &d1, cv::v_float32 &w0, cv::v_float32 &w1) const {
    w0 = cv::v_lut(cw, d0);
    w1 = cv::v_lut(cw, d1);
  }
};
#endif

}  // namespace
}  // namespace uwar::imgproc::bilateral_detail
