/* UwRgbFrame: a video frame of any format the detectors take, worked on as packed RGB, in place.
 * The colour enhancers' base (UwColorEnhancer) and uwauto's colour arms (through UwYEnhancer's
 * process_color) share it, so a colour arm of uwauto is the colour element's code path.
 *
 * Packed RGB formats: the frame's own plane, in place. I420, YV12, NV12, NV21 at even sizes:
 * OpenCV's SIMD BT.601 conversions to and from one RGB scratch frame (uwar::imgproc::Yuv420Rgb).
 * Y42B, Y444 and odd-sized 4:2:0: GstVideoConverter (one thread, told to read BT.601 limited
 * range like the OpenCV path). GRAY8: RGB with R = G = B, the result's BT.601 luma written back.
 * The path is picked once per caps (set_info); scratch is kept across frames. */
#pragma once

#include <string>

#include <gst/video/video.h>
#include <opencv2/core.hpp>

#include "uwar/imgproc/gray.hpp"
#include "uwar/imgproc/yuv420.hpp"

class UwRgbFrame {
 public:
  /* The callback: enhance the packed 8-bit image (3 or 4 channels, `layout` says where R, G,
   * B sit) in place; FALSE with *error to fail. */
  using Process = gboolean (*)(void *data, cv::Mat &image, const uwar::imgproc::PackedLayout &layout,
                               std::string *error);

  UwRgbFrame() = default;
  UwRgbFrame(const UwRgbFrame &) = delete;
  UwRgbFrame &operator=(const UwRgbFrame &) = delete;
  ~UwRgbFrame() { clear(); }

  /* Picks the path for these caps. FALSE with *error when the format cannot be converted. */
  bool set_info(const GstVideoInfo *info, std::string *error);
  /* Frees the converters (stop); the scratch frame is kept for the next start. */
  void clear();
  /* Runs process on the frame as packed RGB and writes the result back into the frame. */
  gboolean run(GstVideoFrame *frame, Process process, void *data, std::string *error);
  const uwar::imgproc::PackedLayout &layout() const { return layout_; }
  bool ready() const { return path_ != kNone; }

 private:
  enum Path { kNone, kPacked, kGray, kYuv420, kConverted };
  Path path_ = kNone;
  uwar::imgproc::PackedLayout layout_;
  uwar::imgproc::Yuv420Rgb yuv_;
  cv::Mat rgb_scratch_;
  GstVideoConverter *to_rgb_ = nullptr, *from_rgb_ = nullptr;
  GstVideoInfo rgb_info_;
  GstBuffer *rgb_buffer_ = nullptr;
  void clear_conversion();
};
