// Box means without OpenCV's per-call filter engines, borders and buffers: the detectors
// and enhancers call them on every frame, and once their outputs and scratch have the
// frame's size they allocate nothing (docs/performance.md, "Heap allocations"). Each gives
// what the OpenCV call named gives (tests/test_uwaruco.cpp, tests/test_fusion_bcp.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// cv::blur(src, dst, {k, k}, {-1, -1}, BORDER_REPLICATE) for CV_8UC1 and odd k: the box
// sum divided by k*k, rounded (OpenCV 4.6 rounds exactly; tested on every sum for k 3, 5,
// 9, 15). Unlike OpenCV on a ROI, it never reads outside src. colsum is scratch.
void box_mean(const cv::Mat &src, int k, cv::Mat &dst, std::vector<int> &colsum);

// cv::boxFilter(src, dst, CV_32F, {2r+1, 2r+1}, {-1, -1}, true, border) for CV_32FC1, border
// BORDER_REFLECT or BORDER_REPLICATE, any r (the border repeats as OpenCV's does when r
// exceeds the image). Sums in double as OpenCV does, so it agrees to float rounding
// (tested within 2e-6 on [0, 1] data); the dehazing filters' box means. Scratch is reused.
struct BoxMeanF32Scratch {
  std::vector<double> colsum;  // the 2r+1 rows around the current one, per bordered column
  std::vector<int> xmap, ymap;  // bordered index -> source index
  int w = -1, h = -1, r = -1, border = -1;
};
void box_mean_f32(const cv::Mat &src, int r, int border, cv::Mat &dst, BoxMeanF32Scratch &scratch);

}  // namespace uwar::imgproc
