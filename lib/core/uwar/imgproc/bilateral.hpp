// cv::bilateralFilter(src, dst, -1, sigma_color, sigma_space, BORDER_REFLECT_101) for
// CV_8UC1, in place (uwbilateral), without heap allocation per frame: OpenCV copies the frame
// with borders, rebuilds its weight tables and allocates a row buffer per stripe on every call
// (about 1,100 allocations and 19 MB per 1080p grey frame).
//
// Output is bit-identical to OpenCV 4.6's: same float weight tables, and every pixel's
// sums are built in the same order with the same roundings (fused multiply-add where
// OpenCV's AVX2 code uses it) as the code path OpenCV dispatches to on this CPU (AVX2 if
// present, else its SSE2 baseline). Where the CPU also has AVX-512 the AVX2 order is
// computed 16 lanes at a time, with the colour weights looked up in registers rather than
// gathered (3.8x OpenCV's speed on 1080p frames, one core). A view is filtered as an
// isolated image (never reads outside it), like bilateralFilter on a copy of the view.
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
  // Where the CPU has AVX-512, its 16-lane kernel is used (same results as the 8-lane AVX2
  // one, faster); false keeps to the AVX2 kernel, so that tests cover both.
  void allow_avx512(bool allow) { avx512_off_ = !allow; }

 private:
  void set_params(double sigma_color, double sigma_space);
  // Filters y in place.
  void run(cv::Mat &y, int border);

  bool avx512_off_ = false;
  double sigma_color_ = -1, sigma_space_ = -1;
  int radius_ = 0;
  std::vector<float> color_weight_;  // by |difference| 0..255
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
