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
void filter_row3_baseline(const Row &row) {
#if CV_SIMD
  filter_row3_impl(row, GatherLut{row.color_weight});
#else
  filter_row3_impl(row, 0);
#endif
}
}  // namespace bilateral_detail

void BilateralFilter::set_params(int channels, int diameter, double sigma_color, double sigma_space) {
  if (channels == channels_ && diameter == diameter_ && sigma_color == sigma_color_ && sigma_space == sigma_space_)
    return;
  channels_ = channels;
  diameter_ = diameter;
  sigma_color_ = sigma_color;
  sigma_space_ = sigma_space;
  // OpenCV's tables (bilateral_filter.dispatch.cpp): exp in double, stored as float; the
  // colour table has 256 entries per channel, indexed by the summed |differences|.
  const double sc = sigma_color > 0 ? sigma_color : 1, ss = sigma_space > 0 ? sigma_space : 1;
  const double color_coeff = -0.5 / (sc * sc), space_coeff = -0.5 / (ss * ss);
  radius_ = std::max(diameter <= 0 ? cvRound(ss * 1.5) : diameter / 2, 1);
  color_weight_.resize(256 * (size_t) channels);
  for (int i = 0; i < 256 * channels; ++i) color_weight_[i] = (float) std::exp(i * i * color_coeff);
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
  set_params(1, 0, sigma_color, sigma_space);
  run(y, y, cv::BORDER_REFLECT_101);
}

void BilateralFilter::apply(const cv::Mat &src, cv::Mat &dst, int diameter, double sigma_color, double sigma_space,
                            int border) {
  CV_Assert(src.type() == CV_8UC3);
  border &= ~cv::BORDER_ISOLATED;  // a view is always filtered as an isolated image
  CV_Assert(border == cv::BORDER_REFLECT_101 || border == cv::BORDER_REPLICATE);
  if (&dst != &src && (dst.size() != src.size() || dst.type() != CV_8UC3)) dst.create(src.size(), CV_8UC3);
  if (src.empty()) return;
  set_params(3, diameter, sigma_color, sigma_space);
  run(src, dst, border);
}

void BilateralFilter::run(const cv::Mat &src, cv::Mat &dst, int border) {
  const int cn = src.channels();
  const int W = src.cols, H = src.rows, r = radius_, slots = 2 * r + 1;
  const size_t row_bytes = (size_t) W * cn;
  ring_step_ = (size_t) (W + 2 * r) * cn;
  if (ring_.size() < ring_step_ * slots) ring_.resize(ring_step_ * slots);  // first frame, wider frame
  // Border pixels (repeatedly reflected on images narrower than r).
  border_x_.resize(2 * r);
  for (int t = 0; t < r; ++t) {
    border_x_[t] = cv::borderInterpolate(t - r, W, border);
    border_x_[r + t] = cv::borderInterpolate(W + t, W, border);
  }
  auto slot = [&](int p) { return ring_.data() + (size_t) (p % slots) * ring_step_; };
  auto load = [&](int p) {
    const uint8_t *s = src.ptr<uint8_t>(p);
    uint8_t *d = slot(p);
    std::memcpy(d + (size_t) r * cn, s, row_bytes);
    for (int t = 0; t < r; ++t)
      for (int ch = 0; ch < cn; ++ch) {
        d[(size_t) t * cn + ch] = s[(size_t) border_x_[t] * cn + ch];
        d[(size_t) (r + W + t) * cn + ch] = s[(size_t) border_x_[r + t] * cn + ch];
      }
  };
  // OpenCV runs its AVX2 code (which fuses multiply-adds) where checkHardwareSupport reports
  // AVX2, whatever it says of FMA3, else its baseline; checkHardwareSupport honours
  // OPENCV_CPU_DISABLE as its dispatch does. So the same test picks ours, and the CPU itself
  // is asked for FMA (the variable can hide it from OpenCV, not from the CPU). Its AVX2
  // order is computed 16 lanes at a time where AVX-512 is there too (one channel only).
  using namespace bilateral_detail;
  const bool avx2 = have_avx2_kernel() && cv::checkHardwareSupport(CV_CPU_AVX2) && cpu_has_fma();
  void (*filter_row)(const Row &) = filter_row_baseline;
  if (cn == 3)
    filter_row = avx2 ? filter_row3_avx2 : filter_row3_baseline;
  else if (avx2)
    filter_row = have_avx512_kernel() && cv::checkHardwareSupport(CV_CPU_AVX512_SKX) && !avx512_off_
                     ? filter_row_avx512
                     : filter_row_avx2;
  const int taps = (int) space_weight_.size();
  int loaded = -1;  // rows 0..loaded are (or were) in the ring
  for (int i = 0; i < H; ++i) {
    // Row i needs rows i - r .. i + r (border rows mapped into 0 .. H - 1), all of them still
    // the original where dst is src: output row i is written only after row i + r is in the ring.
    for (const int last = std::min(H - 1, i + r); loaded < last;) load(++loaded);
    for (int d = -r; d <= r; ++d) window_rows_[d + r] = slot(cv::borderInterpolate(i + d, H, border)) + (size_t) r * cn;
    for (int k = 0; k < taps; ++k) offset_ptr_[k] = window_rows_[offset_dy_[k] + r] + offset_dx_[k] * cn;
    filter_row(Row{offset_ptr_.data(), slot(i) + (size_t) r * cn, space_weight_.data(), color_weight_.data(), taps, W,
                   dst.ptr<uint8_t>(i)});
  }
}

}  // namespace uwar::imgproc
