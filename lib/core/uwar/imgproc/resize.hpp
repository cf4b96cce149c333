// Area resizing (cv::resize INTER_AREA) of 8-bit planes without OpenCV's per-call heap
// buffers: uwaruco shrinks every frame before its threshold passes. Each gives what the
// OpenCV call named gives (tests/test_uwaruco.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// cv::resize(src, dst, {src.cols / 2, src.rows / 2}, 0, 0, INTER_AREA) for CV_8UC1 of even
// width and height: each pixel the rounded mean of its 2x2 block.
void halve_area(const cv::Mat &src, cv::Mat &dst);

// cv::resize(src, dst, size, 0, 0, INTER_AREA) for CV_8UC1, any shrink: by whole factors
// (1920x1080 to 640x360) OpenCV's integer block sums, by others (1280x720 to 960x540) its
// weights and float sums, in the same order. Tables and row buffers live in scratch,
// rebuilt only when the sizes change.
struct AreaResizeScratch {
  struct Tap {
    int di, si;
    float alpha;
  };
  cv::Size from, to;
  std::vector<Tap> xtab, ytab;
  std::vector<float> buf, sum;
  std::vector<uint32_t> whole_sum;  // whole factors: column sums of a row of blocks
  std::vector<uint8_t> whole_lut;   // and the rounding of each possible block sum
};
void area_resize(const cv::Mat &src, cv::Size size, cv::Mat &dst, AreaResizeScratch &scratch);

}  // namespace uwar::imgproc
