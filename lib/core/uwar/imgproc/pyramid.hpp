// The rows of cv::pyrUp one at a time, for uwfusion's pyramid blend (blend_pair), which uses
// each expanded row once: the upsampled image is never stored. The same floats as cv::pyrUp
// (OpenCV 4.6 on SSE2; tests/test_fusion_bcp.cpp, FusionLib.PyramidFiltersMatchOpenCV).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "uwar/imgproc/backend.hpp"

namespace uwar::imgproc {

// cv::pyrUp(src, dst, size) for CV_32FC1 and CV_32FC3, size (2w + {-1, 0, 1}, 2h + {-1, 0, 1}),
// one row at a time: zero insertion then [1 4 6 4 1] / 8 along rows and columns, OpenCV's edge
// rules (reflected at the start, repeated at the end, an odd extra row copied as OpenCV does).
// Bit-identical to OpenCV 4.6 wherever OpenCV defines its result (a size.width of 2 w + 1 on
// three channels gets OpenCV 4.6 a last column read from a buffer it never wrote; here it
// repeats the column before; fusion's sizes are 2 w or 2 w - 1). row(y, out) writes row y. Rows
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
