// The bilateral row kernel with OpenCV's AVX-512 universal intrinsics (16 lanes), giving
// the results of OpenCV's AVX2 code (its bilateral filter has no AVX-512 version): same
// per-pixel operations, same vector/tail column split. Built with -mavx512f -mavx512bw
// -mavx512dq -mavx512vl -mavx512cd -mavx2 -mfma -ffp-contract=off (lib/meson.build); called
// only where OpenCV dispatches to AVX2 and the CPU has AVX-512 (SKX set). As in
// bilateral_avx2.cpp, OpenCV's headers are told the instruction set and a HAL namespace
// of their own.
#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512DQ__) && defined(__AVX512VL__) && \
    defined(__AVX512CD__) && defined(__FMA__)
#include <immintrin.h>
#define CV_SSE3 1
#define CV_SSSE3 1
#define CV_SSE4_1 1
#define CV_SSE4_2 1
#define CV_POPCNT 1
#define CV_AVX 1
#define CV_AVX2 1
#define CV_FMA3 1
#define CV_AVX_512F 1
#define CV_AVX512_COMMON 1
#define CV_AVX512_SKX 1
#define CV_CPU_OPTIMIZATION_HAL_NAMESPACE hal_AVX512_SKX
#define CV_CPU_OPTIMIZATION_HAL_NAMESPACE_BEGIN namespace hal_AVX512_SKX {
#define CV_CPU_OPTIMIZATION_HAL_NAMESPACE_END }
#include <opencv2/core/hal/intrin.hpp>
#if !CV_SIMD512
#error "512-bit universal intrinsics expected"
#endif
#define UWAR_BILATERAL_OPENCV_LANES 8
#define UWAR_BILATERAL_FMA 1
#include "uwar/imgproc/bilateral_row_impl.hpp"

namespace uwar::imgproc::bilateral_detail {
namespace {

// Gathers are most of this filter's time with AVX2 (about 4/5). AVX-512 looks the table up
// in registers instead: vpermt2ps reads 32 entries, so C chunks cover color_weight[0 ..
// 32 C), the rest of the table being zero (C = 1 at sigma-color up to about 2.2, 8 for the
// whole table). Differences below 32 (smooth areas) take one permute. No universal
// intrinsic permutes by a variable index, hence the raw AVX-512 here; the values are the
// table's, so the result is unchanged.
template <int C>
struct PermuteLut {
  __m512 t[2 * C];
  explicit PermuteLut(const float *cw) {
    for (int q = 0; q < 2 * C; ++q) t[q] = _mm512_loadu_ps(cw + 16 * q);
  }
  __m512 first(__m512i d) const { return _mm512_permutex2var_ps(t[0], d, t[1]); }  // d < 32
  __m512 all(__m512i d) const {
    __m512 v = first(d);
    const __m512i chunk = _mm512_srli_epi32(d, 5);
    for (int c = 1; c < C; ++c)
      v = _mm512_mask_mov_ps(v, _mm512_cmpeq_epi32_mask(chunk, _mm512_set1_epi32(c)),
                             _mm512_permutex2var_ps(t[2 * c], d, t[2 * c + 1]));
    if (C < 8) v = _mm512_maskz_mov_ps(_mm512_cmplt_epi32_mask(chunk, _mm512_set1_epi32(C)), v);
    return v;
  }
  static bool small(__m512i d) { return _mm512_test_epi32_mask(d, _mm512_set1_epi32(~31)) == 0; }
  cv::v_float32 one(const cv::v_int32 &d) const {
    return cv::v_float32(C == 1 || !small(d.val) ? all(d.val) : first(d.val));
  }
  void pair(const cv::v_int32 &d0, const cv::v_int32 &d1, cv::v_float32 &w0, cv::v_float32 &w1) const {
    if (C > 1 && small(_mm512_or_si512(d0.val, d1.val))) {
      w0 = cv::v_float32(first(d0.val));
      w1 = cv::v_float32(first(d1.val));
    } else {
      w0 = cv::v_float32(all(d0.val));
      w1 = cv::v_float32(all(d1.val));
    }
  }
};

template <int C>
void run(const Row &row) {
  filter_row_impl(row, PermuteLut<C>(row.color_weight));
}

}  // namespace

bool have_avx512_kernel() { return true; }

void filter_row_avx512(const Row &row) {
  int nonzero = 256;  // color_weight is decreasing: zero from some index on
  while (nonzero > 0 && row.color_weight[nonzero - 1] == 0.f) --nonzero;
  switch ((nonzero + 31) / 32) {
    case 0:
    case 1: run<1>(row); break;
    case 2: run<2>(row); break;
    case 3: run<3>(row); break;
    case 4: run<4>(row); break;
    case 5: run<5>(row); break;
    case 6: run<6>(row); break;
    case 7: run<7>(row); break;
    default: run<8>(row); break;
  }
  _mm256_zeroupper();
}
}  // namespace uwar::imgproc::bilateral_detail
#else
#include <opencv2/core.hpp>

#include "uwar/imgproc/bilateral_row.hpp"
namespace uwar::imgproc::bilateral_detail {
bool have_avx512_kernel() { return false; }
void filter_row_avx512(const Row &) { CV_Error(cv::Error::StsNotImplemented, "built without AVX-512"); }
}  // namespace uwar::imgproc::bilateral_detail
#endif
