// Area resizing (cv::resize INTER_AREA) of 8-bit planes: uwaruco shrinks every frame before its
// threshold passes. It gives what the OpenCV call gives (tests/test_uwaruco.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// cv::resize(src, dst, size, 0, 0, INTER_AREA) for CV_8UC1, any shrink. By whole factors of
// more than 2x2 pixels (1920x1080 to 640x360) OpenCV's integer block sums and rounding, 2.5x
// OpenCV's speed (its general area path); halving and factors that are not whole (1280x720 to
// 960x540) are OpenCV's call, which is as fast there. The table and row sums live in scratch.
struct AreaResizeScratch {
  std::vector<uint32_t> whole_sum;  // column sums of a row of blocks
  std::vector<uint8_t> whole_lut;   // and the rounding of each possible block sum
};
void area_resize(const cv::Mat &src, cv::Size size, cv::Mat &dst, AreaResizeScratch &scratch);

}  // namespace uwar::imgproc
