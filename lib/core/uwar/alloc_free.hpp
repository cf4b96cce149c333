// OpenCV operations the detectors call on every frame, re-done so that they allocate
// nothing once their outputs and scratch have the frame's size: OpenCV's versions build
// filter engines, borders and buffers on the heap per call (docs/performance.md, "Heap
// allocations"). Each gives what the OpenCV call named gives (tests/test_uwaruco.cpp).
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace uwar {

// cv::blur(src, dst, {k, k}, {-1, -1}, BORDER_REPLICATE) for CV_8UC1 and odd k: the box
// sum divided by k*k, rounded (OpenCV 4.6 rounds exactly; tested on every sum for k 3, 5,
// 9, 15). Unlike OpenCV on a ROI, it never reads outside src. colsum is scratch.
void box_mean(const cv::Mat &src, int k, cv::Mat &dst, std::vector<int> &colsum);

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

// cv::dilate(src, dst, getStructuringElement(MORPH_RECT, {w, h}), {-1, -1}, 1,
// BORDER_REPLICATE) for CV_8UC1, any w, h >= 1: the maximum over the w x h rectangle
// anchored at its centre (w / 2, h / 2), the edges clamped. Exact; tmp is scratch.
void rect_max(const cv::Mat &src, int w, int h, cv::Mat &dst, cv::Mat &tmp);

// cv::erode / cv::dilate(src, dst, 3x3, iterations = r, BORDER_REPLICATE) for CV_8UC1:
// the minimum / maximum over the (2r+1)^2 square, clamped at the edges. tmp is scratch.
void square_min(const cv::Mat &src, int r, cv::Mat &dst, cv::Mat &tmp);
void square_max(const cv::Mat &src, int r, cv::Mat &dst, cv::Mat &tmp);

// cv::cornerSubPix(gray, corners, {half, half}, {-1, -1}, criteria) for CV_8UC1: the same
// iteration (Gaussian-weighted gradients of a bilinear patch around each corner, replicated
// at the image edges) in double precision; patch is scratch.
void corner_subpix(const cv::Mat &gray, std::vector<cv::Point2f> &corners, int half, const cv::TermCriteria &criteria,
                   std::vector<float> &patch);

// cv::Laplacian(src, dst, CV_16S, 1, 1, 0, BORDER_REPLICATE) for CV_8UC1: the 4-neighbour
// Laplacian up + down + left + right - 4 centre, edges clamped. Exact (OpenCV's float sums
// of integers are exact too). Unlike OpenCV on a ROI, it never reads outside src. dst must
// not be src.
void laplacian4(const cv::Mat &src, cv::Mat &dst);

// cv::GaussianBlur(src, dst, {5, 5}, 0, 0, BORDER_REPLICATE) for CV_8UC3: OpenCV's 8-bit
// fixed-point path, whose kernel for 5 taps and sigma 0 is exactly [1 4 6 4 1] / 16, so each
// pixel is (sum of the 5x5 binomial weights times the pixels + 128) >> 8, per channel, edges
// clamped. Exact; unlike OpenCV on a ROI, it never reads outside src. Summed down the
// columns first, in 16 bits; colsum is scratch (one row per parallel stripe).
void gaussian5x5(const cv::Mat &src, cv::Mat &dst, std::vector<uint16_t> &colsum);

}  // namespace uwar
