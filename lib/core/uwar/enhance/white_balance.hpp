// Percentile white balancing (the chapter's "WB") and its marker-based variant
// (MBUWWB, Cejka et al., GCH 2018): per colour channel, the black-th and white-th
// percentiles of the channel's histogram are mapped linearly to 0 and 255.
// 8-bit only: integer histograms and a 256-entry LUT, no float images.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/imgproc/gray.hpp"

namespace uwar::enhance {

// 256-bin histograms of R, G and B.
struct RgbHistograms {
  std::array<std::array<uint32_t, 256>, 3> bins{};  // [0] R, [1] G, [2] B
  uint64_t count = 0;                                // pixels counted
};

// The stretch of each channel: value low[c] maps to 0, high[c] to 255.
struct RgbStretch {
  std::array<int, 3> low{{0, 0, 0}};  // R, G, B
  std::array<int, 3> high{{255, 255, 255}};
  bool operator==(const RgbStretch &o) const { return low == o.low && high == o.high; }
};

// Histograms of the packed image. With a non-empty mask (CV_8UC1, same size, nonzero =
// counted) only masked pixels count, and only inside `roi` (the mask's bounding box,
// or the whole image when empty) is looked at.
void rgb_histograms(const cv::Mat &packed, const imgproc::PackedLayout &layout, RgbHistograms &out,
                    const cv::Mat &mask = cv::Mat(), cv::Rect roi = cv::Rect());

// low = the smallest value v with count(<= v) > black% of the pixels (black 0: the
// minimum); high = the smallest v with count(<= v) >= white% (white 100: the maximum).
// So at most black% of the pixels lie below low and at most (100 - white)% above high.
// Needs 0 <= black < white <= 100 and a non-empty histogram.
RgbStretch percentile_stretch(const RgbHistograms &h, double black, double white);

// Why percentile_stretch cannot take these percentiles ("black-percentile (B) must be below
// white-percentile (W)"), or "" when black < white. The elements check their settings with it.
std::string percentile_problem(double black, double white);

// The LUT of a stretch for cv::LUT on this layout (1x256, pixel_stride channels; the
// padding/alpha byte maps to itself). A channel with high <= low is left unchanged.
// out = clamp(round((v - low) * 255 / (high - low)), 0, 255).
void stretch_lut(const RgbStretch &s, const imgproc::PackedLayout &layout, cv::Mat &lut);

// Applies the LUT in place.
void apply_lut(cv::Mat &packed, const cv::Mat &lut);

// The whole percentile white balance of one image, in place (the "WB" enhancer).
RgbStretch white_balance(cv::Mat &packed, const imgproc::PackedLayout &layout, double black, double white,
                         RgbHistograms &hist_scratch, cv::Mat &lut_scratch);

// MBUWWB's region: the union of the marker quads (8 floats each, corner order), each
// grown about its centre so that every side moves outwards by margin x the marker's
// size, scaled from a (from_w x from_h) frame into mask's size. Fills mask (reallocated
// only when its size changes) and returns the bounding box of what it drew (empty when
// nothing lies inside the image).
cv::Rect marker_region_mask(const std::vector<float> &quads, int from_w, int from_h, double margin,
                            cv::Size size, cv::Mat &mask);

// MBUWWB's stretch of one image: the percentiles of each channel's histogram over the marker
// region (marker_region_mask of quads with margin, in mask). False, *out untouched, when no
// marker pixel lies inside the image (no quads, or all outside): the caller falls back.
bool marker_stretch(const cv::Mat &packed, const imgproc::PackedLayout &layout, const std::vector<float> &quads,
                    int from_w, int from_h, double margin, double black, double white, RgbHistograms &hist_scratch,
                    cv::Mat &mask_scratch, RgbStretch *out);

}  // namespace uwar::enhance
