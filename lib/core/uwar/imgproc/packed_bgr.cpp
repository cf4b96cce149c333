#include "uwar/imgproc/packed_bgr.hpp"

namespace uwar::imgproc {

void packed_to_bgr(const cv::Mat &packed, const PackedLayout &layout, cv::Mat &bgr) {
  CV_Assert(packed.depth() == CV_8U && packed.channels() == layout.pixel_stride);
  bgr.create(packed.size(), CV_8UC3);
  const int from_to[] = {layout.b, 0, layout.g, 1, layout.r, 2};
  cv::mixChannels(&packed, 1, &bgr, 1, from_to, 3);
}

void bgr_to_packed(const cv::Mat &bgr, const PackedLayout &layout, cv::Mat &packed) {
  CV_Assert(bgr.type() == CV_8UC3 && packed.depth() == CV_8U &&
            packed.channels() == layout.pixel_stride && bgr.size() == packed.size());
  if (is_bgr(layout)) {
    bgr.copyTo(packed);
    return;
  }
  const int from_to[] = {0, layout.b, 1, layout.g, 2, layout.r};
  cv::mixChannels(&bgr, 1, &packed, 1, from_to, 3);
}

}  // namespace uwar::imgproc
