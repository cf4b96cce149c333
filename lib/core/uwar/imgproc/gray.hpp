// Grey views and conversions for the frame layouts GStreamer hands us.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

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

namespace uwar::imgproc {

// The luma of one frame, for algorithms that look at a few regions of it (uwtrack): a view
// of the frame's luma plane, or a packed RGB frame converted on demand, tile by tile, only
// where ensure() asks (BT.601, as packed_to_gray). The full-size scratch is allocated when
// the frame size changes, never per frame.
class LazyLuma {
 public:
  static constexpr int kTile = 64;
  // A luma plane: everything available, no copy.
  void set_plane(const cv::Mat &gray);
  // A packed RGB image (kept as a view: it must outlive the frame's use): nothing converted.
  void set_packed(const cv::Mat &packed, const PackedLayout &layout);
  // The frame's luma, valid inside every region ensured since set_*().
  const cv::Mat &mat() const { return gray_; }
  // Converts the tiles r touches (clipped to the frame) that are not converted yet.
  void ensure(const cv::Rect &r);
  // Pixels converted since set_*() (0 for a plane).
  long converted_pixels() const { return converted_; }

 private:
  cv::Mat packed_, gray_, scratch_;
  PackedLayout layout_;
  bool lazy_ = false;
  int tiles_x_ = 0, tiles_y_ = 0;
  std::vector<uint8_t> done_;
  long converted_ = 0;
};

}  // namespace uwar::imgproc
