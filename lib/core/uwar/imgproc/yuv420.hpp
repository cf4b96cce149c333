// 4:2:0 frames (I420, YV12, NV12, NV21) to and from packed 3-byte RGB with OpenCV's SIMD
// conversions, for the colour enhancers on decoder output. The Y'CbCr is read and
// written as BT.601 limited range (OpenCV's convention, whatever the stream's caps say):
// the round trip is its own inverse up to rounding, and a per-channel stretch only runs
// in slightly different RGB primaries. Chroma is upsampled by replication and taken
// back from each 2x2 block. Even width and height only (OpenCV's requirement).
#pragma once

#include <opencv2/core.hpp>

namespace uwar::imgproc {

// Plane views of one 4:2:0 frame (stride honoured). I420: u and v (w/2 x h/2, CV_8UC1);
// NV12: uv (w/2 x h/2, CV_8UC2, U first) and u, v empty.
// NV21: uv holds V first (v_first). YV12 is I420 with the u and v views swapped.
struct Yuv420Views {
  cv::Mat y, u, v, uv;
  bool v_first = false;
};

class Yuv420Rgb {
 public:
  static bool supported(int width, int height) { return width > 0 && height > 0 && width % 2 == 0 && height % 2 == 0; }
  // frame -> rgb (CV_8UC3, R G B order; reallocated only when the size changes).
  void to_rgb(const Yuv420Views &frame, cv::Mat &rgb);
  // rgb -> the frame's planes, in place.
  void from_rgb(const cv::Mat &rgb, Yuv420Views &frame);

 private:
  // OpenCV's I420 layout (h * 3/2 rows of w bytes). Used when the frame's planes are
  // not laid out that way already (padded strides, separate memory, NV12).
  cv::Mat packed_;
  bool view_as_packed(const Yuv420Views &frame, cv::Mat &packed) const;
};

}  // namespace uwar::imgproc
