// Luma (single-channel, 8-bit) enhancers of the chapter, in place on a cv::Mat view.
// Every function takes the plane as a view (stride honoured) and writes the result back
// into it; scratch Mats are the caller's, kept across frames so nothing is allocated
// per frame once the size is known.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "uwar/imgproc/bilateral.hpp"
#include "uwar/imgproc/clahe.hpp"
#include "uwar/imgproc/gaussian_blur.hpp"
#include "uwar/imgproc/gray.hpp"

namespace uwar::enhance {

// Gaussian filter, kernel size from sigma as OpenCV chooses it (about 6 sigma + 1): exactly
// cv::GaussianBlur(..., BORDER_REFLECT_101), in place (cv::GaussianBlur would clone the
// frame and allocate its filter buffers on every call). sigma <= 0 is the identity.
// blur: the caller's, kept across frames.
void gaussian(cv::Mat &y, double sigma, imgproc::GaussianBlur &blur);

// Median filter with an odd window (3, 5, 7, ...); window 1 is the identity.
// OpenCV's median reads neighbours it has already written when run in place, so the
// input is copied into scratch first.
void median(cv::Mat &y, int window, cv::Mat &scratch);

// Bilateral filter, the neighbourhood diameter derived from sigma_space (OpenCV: d = -1),
// equal to cv::bilateralFilter with BORDER_REFLECT_101; either sigma <= 0 is the identity.
// filter: tables and row ring kept across frames (BilateralFilter, bilateral.hpp).
void bilateral(cv::Mat &y, double sigma_color, double sigma_space, imgproc::BilateralFilter &filter);

// Global histogram equalization (cv::equalizeHist).
void equalize(cv::Mat &y);

// CLAHE (contrast-limited adaptive histogram equalization): class Clahe in clahe.hpp, ours,
// equal to OpenCV's and allocation-free.

// Unsharp mask ("deblur"): out = (1 + weight) * in - weight * Gaussian(in, sigma), on 8-bit
// with saturation. weight 0 or sigma 0 is the identity. blur and blurred: the caller's,
// kept across frames (cv::addWeighted allocates nothing).
void unsharp(cv::Mat &y, double sigma, double weight, imgproc::GaussianBlur &blur, cv::Mat &blurred);

// Packed RGB images through their luma: the BT.601 luma of each pixel goes into y
// (packed_luma: bit-exact uwar::packed_to_gray, 16 pixels at a time); after y is enhanced,
// apply_luma_change adds (new Y - old Y) to R, G and B. That is exactly converting to
// YCbCr, replacing Y and converting back (R, G, B are Y plus a function of Cb, Cr
// alone), without storing the chroma planes.
// Both are SIMD (OpenCV's universal intrinsics, 16-bit fixed point).
void packed_luma(const cv::Mat &packed, const imgproc::PackedLayout &layout, cv::Mat &y);
void apply_luma_change(cv::Mat &packed, const imgproc::PackedLayout &layout, const cv::Mat &y_new);

}  // namespace uwar::enhance
