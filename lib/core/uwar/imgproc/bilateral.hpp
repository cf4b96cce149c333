// cv::bilateralFilter(src, dst, -1, sigma_color, sigma_space, BORDER_REFLECT_101) for
// CV_8UC1, in place, and cv::bilateralFilter(src, dst, d, sigma_color, sigma_space, border)
// for CV_8UC3 (BGR; REFLECT_101 or REPLICATE), without heap allocation per frame: OpenCV
// copies the frame with borders, rebuilds its weight tables and allocates a row buffer per
// stripe on every call (about 1,100 allocations and 19 MB per 1080p grey frame, 39.6 MB BGR).
//
// Output is bit-identical to OpenCV 4.6's: same float weight tables, and every pixel's
// sums are built in the same order with the same roundings (fused multiply-add where
// OpenCV's AVX2 code uses it) as the code path OpenCV dispatches to on this CPU (AVX2 if
// present, else its SSE2 baseline). Where the CPU also has AVX-512 the AVX2 order is
// computed 16 lanes at a time, with the colour weights looked up in registers rather than
// gathered (5x OpenCV's speed on 1080p frames). BGR: OpenCV's colour table of 768 weights
// by |db| + |dg| + |dr|, each channel rounded from sum * (1 / wsum), its AVX2 order on 8
// lanes (also where AVX-512 is there) or its SSE2 one (1.5x OpenCV's speed at uwfusion's
// defaults with AVX2). A view is filtered as an isolated image (never reads outside it),
// like bilateralFilter on a copy of the view.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

class BilateralFilter {
 public:
  // Filters y (CV_8UC1, any stride) in place. sigma <= 0 is taken as 1, as OpenCV does.
  // Tables are rebuilt when a sigma changes, the row ring when the width or the radius grows.
  void apply(cv::Mat &y, double sigma_color, double sigma_space);
  // cv::bilateralFilter(src, dst, diameter, sigma_color, sigma_space, border) for CV_8UC3
  // (BGR), bit-identical to it. diameter <= 0: from sigma_space, as OpenCV does; border:
  // BORDER_REFLECT_101 (BORDER_DEFAULT) or BORDER_REPLICATE. dst is (re)allocated only when
  // its size or type differs; dst may be src (rows are read from the ring).
  void apply(const cv::Mat &src, cv::Mat &dst, int diameter, double sigma_color, double sigma_space,
             int border = cv::BORDER_REFLECT_101);
  // Where the CPU has AVX-512, its 16-lane kernel is used (same results as the 8-lane AVX2
  // one, faster); false keeps to the AVX2 kernel, so that tests cover both.
  void allow_avx512(bool allow) { avx512_off_ = !allow; }

 private:
  void set_params(int channels, int diameter, double sigma_color, double sigma_space);
  // Filters src rows into dst rows (both CV_8UC1 or both CV_8UC3, same size).
  void run(const cv::Mat &src, cv::Mat &dst, int border);

  bool avx512_off_ = false;
  int channels_ = 0, diameter_ = 0;
  double sigma_color_ = -1, sigma_space_ = -1;
  int radius_ = 0;
  std::vector<float> color_weight_;  // by |difference| 0..255 (sum over 3 channels: 0..767)
  std::vector<float> space_weight_;  // by window offset, OpenCV's order (row by row)
  std::vector<int> offset_dy_, offset_dx_;
  // Ring of 2 * radius + 1 source rows, each with radius border pixels either side:
  // row p of the image lives in slot p % (2 * radius + 1) until it is no longer needed.
  std::vector<uint8_t> ring_;
  size_t ring_step_ = 0;
  std::vector<int> border_x_;               // source pixel of each border pixel
  std::vector<const uint8_t *> offset_ptr_;  // per offset: where pixel 0's neighbour is
  std::vector<const uint8_t *> window_rows_;  // per row offset -r..r: its ring row (column 0)
};

}  // namespace uwar::imgproc
