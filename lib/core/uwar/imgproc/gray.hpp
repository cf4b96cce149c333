// Grey views and conversions for the frame layouts GStreamer hands us.
#pragma once

#include <cstddef>
#include <cstdint>

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// A view of a plane: no copy, the stride is honoured.
inline cv::Mat plane_view(uint8_t *data, int width, int height, std::size_t stride, int channels = 1) {
  return cv::Mat(height, width, CV_8UC(channels), data, stride);
}
inline cv::Mat plane_view(const uint8_t *data, int width, int height, std::size_t stride,
                          int channels = 1) {
  return plane_view(const_cast<uint8_t *>(data), width, height, stride, channels);
}

// Where R, G and B sit inside one packed pixel of pixel_stride bytes (3 or 4).
struct PackedLayout {
  int pixel_stride = 3;
  int r = 0, g = 1, b = 2;
};

// BT.601 luma of a packed RGB image into out (reallocated only when its size changes).
void packed_to_gray(const cv::Mat &packed, const PackedLayout &layout, cv::Mat &out);

}  // namespace uwar::imgproc
