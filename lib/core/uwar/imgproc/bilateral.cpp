#include "uwar/imgproc/bilateral.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <opencv2/core/hal/intrin.hpp>

#define UWAR_BILATERAL_OPENCV_LANES 4  // OpenCV's baseline: SSE2, no FMA
#define UWAR_BILATERAL_FMA 0
#include "uwar/imgproc/bilateral_row_impl.hpp"

namespace uwar::imgproc {

namespace {
bool cpu_has_fma() {
#if defined(__x86_64__) || defined(__i386__)
  return __builtin_cpu_supports("fma");
#else
  return false;
#endif
}
}  // namespace

namespace bilateral_detail {
void filter_row_baseline(const Row &row) {
#if CV_SIMD
  filter_row_impl(row, GatherLut{row.color_weight});
#else
  filter_row_impl(row, 0);
#endif
}
}  // namespace bilateral_detail

void BilateralFilter::set_params(double sigma_color, double sigma_space) {
  if (sigma_color == sigma_color_ && sigma_space == sigma_space_) return;
  sigma_color_ = sigma_color;
  sigma_space_ = sigma_space;
  // OpenCV's tables (bilateral_filter.dispatch.cpp): exp in double, stored as float; the
  // colour table has 256 entries, indexed by |difference|; the radius is OpenCV's for d = -1.
  const double sc = sigma_color > 0 ? sigma_color : 1, ss = sigma_space > 0 ? sigma_space : 1;
  const double color_coeff = -0.5 / (sc * sc), space_coeff = -0.5 / (ss * ss);
  radius_ = std::max(cvRound(ss * 1.5), 1);
  color_weight_.resize(256);
  for (int i = 0; i < 256; ++i) color_weight_[i] = (float) std::exp(i * i * color_coeff);
  const size_t square = (size_t) (2 * radius_ + 1) * (2 * radius_ + 1);  // taps <= square
  space_weight_.clear();
  offset_dy_.clear();
  offset_dx_.clear();
  space_weight_.reserve(square);
  offset_dy_.reserve(square);
  offset_dx_.reserve(square);
  for (int i = -radius_; i <= radius_; ++i)
    for (int j = -radius_; j <= radius_; ++j) {
      const double r = std::sqrt((double) i * i + (double) j * j);
      if (r > radius_) continue;
      space_weight_.push_back((float) std::exp(r * r * space_coeff));
      offset_dy_.push_back(i);
      offset_dx_.push_back(j);
    }
  offset_ptr_.resize(space_weight_.size());
  window_rows_.resize(2 * radius_ + 1);
}

void BilateralFilter::apply(cv::Mat &y, double sigma_color, double sigma_space) {
  CV_Assert(y.type() == CV_8UC1);
  if (y.empty()) return;
  set_params(sigma_color, sigma_space);
  run(y, cv::BORDER_REFLECT_101);
}

void BilateralFilter::run(cv::Mat &y, int border) {
  const int W = y.cols, H = y.rows, r = radius_, slots = 2 * r + 1;
  ring_step_ = (size_t) (W + 2 * r);
  if (ring_.size() < ring_step_ * slots) ring_.resize(ring_step_ * slots);  // first frame, wider frame
  // Border pixels (repeatedly reflected on images narrower than r).
  border_x_.resize(2 * r);
  for (int t = 0; t < r; ++t) {
    border_x_[t] = cv::borderInterpolate(t - r, W, border);
    border_x_[r + t] = cv::borderInterpolate(W + t, W, border);
  }
  auto slot = [&](int p) { return ring_.data() + (size_t) (p % slots) * ring_step_; };
  auto load = [&](int p) {
    const uint8_t *s = y.ptr<uint8_t>(p);
    uint8_t *d = slot(p);
    std::memcpy(d + r, s, W);
    for (int t = 0; t < r; ++t) {
      d[t] = s[border_x_[t]];
      d[r + W + t] = s[border_x_[r + t]];
    }
  };
  // OpenCV runs its AVX2 code (which fuses multiply-adds) where checkHardwareSupport reports
  // AVX2, whatever it says of FMA3, else its baseline; checkHardwareSupport honours
  // OPENCV_CPU_DISABLE as its dispatch does. So the same test picks ours, and the CPU itself
  // is asked for FMA (the variable can hide it from OpenCV, not from the CPU). Its AVX2
  // order is computed 16 lanes at a time where AVX-512 is there too.
  using namespace bilateral_detail;
  const bool avx2 = have_avx2_kernel() && cv::checkHardwareSupport(CV_CPU_AVX2) && cpu_has_fma();
  void (*filter_row)(const Row &) = filter_row_baseline;
  if (avx2)
    filter_row = have_avx512_kernel() && cv::checkHardwareSupport(CV_CPU_AVX512_SKX) && !avx512_off_
                     ? filter_row_avx512
                     : filter_row_avx2;
  const int taps = (int) space_weight_.size();
  int loaded = -1;  // rows 0..loaded are (or were) in the ring
  for (int i = 0; i < H; ++i) {
    // Row i needs rows i - r .. i + r (border rows mapped into 0 .. H - 1), all of them still
    // the original: output row i is written only after row i + r is in the ring.
    for (const int last = std::min(H - 1, i + r); loaded < last;) load(++loaded);
    for (int d = -r; d <= r; ++d) window_rows_[d + r] = slot(cv::borderInterpolate(i + d, H, border)) + r;
    for (int k = 0; k < taps; ++k) offset_ptr_[k] = window_rows_[offset_dy_[k] + r] + offset_dx_[k];
    filter_row(Row{offset_ptr_.data(), slot(i) + r, space_weight_.data(), color_weight_.data(), taps, W,
                   y.ptr<uint8_t>(i)});
  }
}

}  // namespace uwar::imgproc
