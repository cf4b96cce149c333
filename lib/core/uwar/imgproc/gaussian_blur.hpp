// Gaussian blur of 8-bit single-channel images, bit-identical to OpenCV 4.6's
// cv::GaussianBlur(src, dst, cv::Size(), sigma, sigma, cv::BORDER_REFLECT_101) on a
// non-ROI 8UC1 Mat, but without its per-call heap allocations and able to run in place.
//
// What OpenCV computes for 8U (its "bit-exact" fixed-point path): kernel size
// cvRound(6 sigma + 1) | 1 (1 along a dimension of length 1), the Gaussian rounded to
// 1/256 steps by error diffusion (the centre tap takes the rest, so the taps sum to 256),
// a horizontal pass into exact 16-bit sums, a vertical pass into exact 32-bit sums and
// (sum + 2^15) >> 16. No rounding happens between the passes, so the result is the exact
// 2-D sum whatever the order of the passes: we run the vertical one first (16-bit, the
// cheap one) and the horizontal one second (32-bit, pairs of taps per multiply).
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// What GaussianBlur::apply does before it blurs, alike in both builds (uwar's and the
// reference build's cv::GaussianBlur): asserts CV_8UC1, not empty, a finite sigma; creates
// dst at src's size unless in place; for sigma <= 0 copies src. False: nothing left to do.
inline bool gaussian_blur_prepare(const cv::Mat &src, cv::Mat &dst, double sigma) {
  CV_Assert(src.type() == CV_8UC1 && !src.empty() && std::isfinite(sigma));
  if (dst.data != src.data) dst.create(src.size(), CV_8UC1);
  CV_Assert(dst.type() == CV_8UC1 && dst.size() == src.size());
  if (sigma > 0) return true;
  if (dst.data != src.data) src.copyTo(dst);
  return false;
}

class GaussianBlur {
 public:
  // dst = Gaussian(src, sigma). dst is src itself (in place: same data) or memory apart
  // from it, created at src's size if it is not already. Any step. sigma <= 0 copies.
  // The buffers are made at the first call for a size and sigma and reused afterwards: no
  // allocation per frame.
  void apply(const cv::Mat &src, cv::Mat &dst, double sigma);
  void apply(cv::Mat &y, double sigma) { apply(y, y, sigma); }

  // OpenCV's 8U kernel for a length n and sigma, in 1/256 (exposed for the tests).
  static std::vector<int> fixed_kernel(int n, double sigma);

  // The two passes, specialised by kernel size (internal to gaussian_blur.cpp).
  using VerticalFn = void (*)(const uint8_t *const *rows, const int16_t *coef, const int16_t *ky, int r,
                              int16_t *t, int cols, uint8_t *save);
  using HorizontalFn = void (*)(const int16_t *t, const int16_t *coef, int npairs, const int16_t *kx,
                                int n, uint8_t *out, int cols);

 private:
  void configure(int cols, int rows, double sigma);

  // Settings the buffers were made for.
  double sigma_ = -1;
  int cols_ = -1, rows_ = -1;
  // The kernels with their zero end taps dropped (they add nothing), in 1/256.
  std::vector<int16_t> kx_, ky_;
  int rx_ = 0, ry_ = 0;  // radii of the trimmed kernels
  std::vector<int16_t> vcoef_, hcoef_;  // the kernels in SIMD lanes, 8 int16 per vector
  VerticalFn vertical_ = nullptr;
  HorizontalFn horizontal_ = nullptr;
  // One vertically filtered row (16-bit, offset to fit int16), with rx_ reflected
  // columns on each side.
  std::vector<int16_t> row_;
  // In place: the originals of the last ry_ rows, which the rows below still read, and
  // of the current one.
  std::vector<uint8_t> ring_;
  std::vector<const uint8_t *> rows_in_;
};

}  // namespace uwar::imgproc
