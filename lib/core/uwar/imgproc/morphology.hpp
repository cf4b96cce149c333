// Rectangular erosion and dilation of 8-bit planes without OpenCV's per-call filter
// engines and borders (uwaruco's threshold clean-up, uwbcp's dark channel). Each gives what
// the OpenCV call named gives (tests/test_uwaruco.cpp, tests/test_fusion_bcp.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// cv::dilate(src, dst, getStructuringElement(MORPH_RECT, {w, h}), {-1, -1}, 1,
// BORDER_REPLICATE) for CV_8UC1, any w, h >= 1: the maximum over the w x h rectangle
// anchored at its centre (w / 2, h / 2), the edges clamped. Exact; tmp is scratch.
void rect_max(const cv::Mat &src, int w, int h, cv::Mat &dst, cv::Mat &tmp);

// cv::erode / cv::dilate(src, dst, 3x3, iterations = r, BORDER_REPLICATE) for CV_8UC1:
// the minimum / maximum over the (2r+1)^2 square, clamped at the edges. tmp is scratch.
void square_min(const cv::Mat &src, int r, cv::Mat &dst, cv::Mat &tmp);
void square_max(const cv::Mat &src, int r, cv::Mat &dst, cv::Mat &tmp);

}  // namespace uwar::imgproc
