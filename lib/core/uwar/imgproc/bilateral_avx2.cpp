// The bilateral row kernel with OpenCV's AVX2 universal intrinsics (8 lanes, FMA3). Built
// with -mavx2 -mfma -ffp-contract=off (lib/meson.build). OpenCV's headers enable 256-bit
// intrinsics only inside its own build, so they are switched on here before any include;
// the HAL namespace is renamed so these inline functions never merge with the baseline ones
// of other files.
#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define CV_SSE3 1
#define CV_SSSE3 1
#define CV_SSE4_1 1
#define CV_SSE4_2 1
#define CV_POPCNT 1
#define CV_AVX 1
#define CV_AVX2 1
#define CV_FMA3 1
#define CV_CPU_OPTIMIZATION_HAL_NAMESPACE hal_AVX2
#define CV_CPU_OPTIMIZATION_HAL_NAMESPACE_BEGIN namespace hal_AVX2 {
#define CV_CPU_OPTIMIZATION_HAL_NAMESPACE_END }
#include <opencv2/core/hal/intrin.hpp>
#if !CV_SIMD256
#error "256-bit universal intrinsics expected"
#endif
#define UWAR_BILATERAL_OPENCV_LANES 8
#define UWAR_BILATERAL_FMA 1
#include "uwar/imgproc/bilateral_row_impl.hpp"

namespace uwar::imgproc::bilateral_detail {
namespace {

// Gathers are most of the time of this filter (about 4/5 here). Differences below 32 are
// looked up with register permutes instead: four vpermps over color_weight[0..31], picked by
// bits 3 and 4 of the index. No universal intrinsic permutes by a variable index, hence the
// raw AVX2 here; the values are the table's, so the result is unchanged.
struct Table32 {
  __m256 t[4];
  explicit Table32(const float *cw) {
    for (int q = 0; q < 4; ++q) t[q] = _mm256_loadu_ps(cw + 8 * q);
  }
  // color_weight[d] for lanes with d < 32 (other lanes: some entry of the first 32).
  __m256 operator()(__m256i d) const {
    const __m256 b3 = _mm256_castsi256_ps(_mm256_slli_epi32(d, 28));  // bit 3 to the sign
    const __m256 b4 = _mm256_castsi256_ps(_mm256_slli_epi32(d, 27));  // bit 4 to the sign
    const __m256 lo = _mm256_blendv_ps(_mm256_permutevar8x32_ps(t[0], d), _mm256_permutevar8x32_ps(t[1], d), b3);
    const __m256 hi = _mm256_blendv_ps(_mm256_permutevar8x32_ps(t[2], d), _mm256_permutevar8x32_ps(t[3], d), b3);
    return _mm256_blendv_ps(lo, hi, b4);
  }
};

// The table is zero from 32 on (sigma-color up to about 2.2, the element's default 2): no
// gather at all, lanes with d >= 32 get 0.
struct ShortLut {
  Table32 t;
  explicit ShortLut(const float *cw) : t(cw) {}
  cv::v_float32 one(const cv::v_int32 &d) const {
    const __m256 in = _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_set1_epi32(32), d.val));
    return cv::v_float32(_mm256_and_ps(t(d.val), in));
  }
  void pair(const cv::v_int32 &d0, const cv::v_int32 &d1, cv::v_float32 &w0, cv::v_float32 &w1) const {
    w0 = one(d0);
    w1 = one(d1);
  }
};

// Any table: permutes when all 16 differences are below 32 (smooth areas), else gathers.
struct MixedLut {
  Table32 t;
  const float *cw;
  explicit MixedLut(const float *table) : t(table), cw(table) {}
  cv::v_float32 one(const cv::v_int32 &d) const {
    if (_mm256_testz_si256(d.val, _mm256_set1_epi32(~31))) return cv::v_float32(t(d.val));
    return cv::v_lut(cw, d);
  }
  void pair(const cv::v_int32 &d0, const cv::v_int32 &d1, cv::v_float32 &w0, cv::v_float32 &w1) const {
    if (_mm256_testz_si256(_mm256_or_si256(d0.val, d1.val), _mm256_set1_epi32(~31))) {
      w0 = cv::v_float32(t(d0.val));
      w1 = cv::v_float32(t(d1.val));
    } else {
      w0 = cv::v_lut(cw, d0);
      w1 = cv::v_lut(cw, d1);
    }
  }
};

}  // namespace

bool have_avx2_kernel() { return true; }

void filter_row_avx2(const Row &row) {
  bool short_table = true;
  for (int d = 32; d < 256 && short_table; ++d) short_table = row.color_weight[d] == 0.f;
  if (short_table)
    filter_row_impl(row, ShortLut(row.color_weight));
  else
    filter_row_impl(row, MixedLut(row.color_weight));
  _mm256_zeroupper();
}
}  // namespace uwar::imgproc::bilateral_detail
#else
#include <opencv2/core.hpp>

#include "uwar/imgproc/bilateral_row.hpp"
namespace uwar::imgproc::bilateral_detail {
bool have_avx2_kernel() { return false; }
void filter_row_avx2(const Row &) { CV_Error(cv::Error::StsNotImplemented, "built without AVX2"); }
}  // namespace uwar::imgproc::bilateral_detail
#endif
