// The 4-neighbour Laplacian (cv::Laplacian, ksize 1) of an 8-bit plane without OpenCV's
// per-call filter engine and border copy: uwfusion's contrast weight on every frame
// (tests/test_fusion_bcp.cpp).
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// cv::Laplacian(src, dst, CV_16S, 1, 1, 0, BORDER_REPLICATE) for CV_8UC1: the 4-neighbour
// Laplacian up + down + left + right - 4 centre, edges clamped. Exact (OpenCV's float sums
// of integers are exact too). Unlike OpenCV on a ROI, it never reads outside src. dst must
// not be src.
void laplacian4(const cv::Mat &src, cv::Mat &dst);

}  // namespace uwar::imgproc
