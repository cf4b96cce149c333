// Sub-pixel corner refinement (cv::cornerSubPix) without OpenCV's per-call buffers:
// uwaruco refines every marker's corners on every frame (tests/test_uwaruco.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// cv::cornerSubPix(gray, corners, {half, half}, {-1, -1}, criteria) for CV_8UC1: the same
// iteration (Gaussian-weighted gradients of a bilinear patch around each corner, replicated
// at the image edges) in double precision; patch is scratch.
void corner_subpix(const cv::Mat &gray, std::vector<cv::Point2f> &corners, int half, const cv::TermCriteria &criteria,
                   std::vector<float> &patch);

}  // namespace uwar::imgproc
