// Gaussian pyramid steps for float images without OpenCV's per-call allocations: cv::pyrDown
// and cv::pyrUp build their border tables and row buffers on the heap on every call (two
// allocations each, 16 of fusion's per frame). These keep them in scratch, reused while the
// sizes and the thread count stay the same, and give OpenCV's floats bit for bit
// (tests/test_fusion_bcp.cpp, FusionLib.PyramidFiltersMatchOpenCV).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "uwar/imgproc/backend.hpp"

namespace uwar::imgproc {

// Row buffers of pyr_down / pyr_up: a few filtered rows per parallel stripe.
struct PyramidScratch {
  std::vector<float> rows;
};

// cv::pyrDown(src, dst) for CV_32FC1 and CV_32FC3: dst ((w + 1) / 2, (h + 1) / 2), the
// 5-tap [1 4 6 4 1] / 16 kernel along rows then columns, BORDER_REFLECT_101 (OpenCV's
// default). Bit-identical to OpenCV 4.6 on SSE2: its vectorised and scalar parts add the
// taps in different orders and both orders are kept where OpenCV uses them.
void pyr_down(const cv::Mat &src, cv::Mat &dst, PyramidScratch &scratch);

// cv::pyrUp(src, dst, size) for CV_32FC1 and CV_32FC3, size (2w + {-1, 0, 1}, 2h + {-1, 0, 1})
// as cv::pyrUp accepts (|size - 2 src| == size % 2): zero insertion then [1 4 6 4 1] / 8
// along rows and columns, OpenCV's edge rules (reflected at the start, repeated at the end,
// an odd extra row / column copied as OpenCV does). Bit-identical to OpenCV 4.6 wherever
// OpenCV defines its result: a size.width of 2 w + 1 on three channels (or on a one-pixel-wide
// src) gets OpenCV 4.6 a last column read from a buffer it never wrote; here it repeats the
// column before, as OpenCV does for one channel. (Fusion's sizes are 2 w or 2 w - 1.)
void pyr_up(const cv::Mat &src, cv::Size size, cv::Mat &dst, PyramidScratch &scratch);

// The rows of pyr_up(src, size) one at a time, for a consumer that uses each row once so the
// upsampled image is never stored: row(y, out) writes row y, the same floats as pyr_up. Rows
// are asked for in increasing order (each parallel stripe makes its own PyrUpRows); buf holds
// buffer_size(src) floats of the caller's scratch (three filtered source rows).
class PyrUpRows {
 public:
  static size_t buffer_size(const cv::Mat &src) { return 3 * row_step(src); }
  PyrUpRows(const cv::Mat &src, cv::Size size, float *buf);
  void row(int y, float *out);

 private:
  static size_t row_step(const cv::Mat &src) { return (size_t) (2 * src.cols + 1) * src.channels(); }
  const cv::Mat &src_;
  int dw_, dh_;
  size_t step_;
  float *ring_;
  bool started_ = false;
  int first_ = 0, next_ = 0;  // the source rows filtered into the ring: [first_, next_)
#if UWAR_IMGPROC_REFERENCE
  cv::Mat full_;  // the reference build: cv::pyrUp of the whole image
#endif
};

}  // namespace uwar::imgproc
