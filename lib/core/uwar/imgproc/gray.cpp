#include "uwar/imgproc/gray.hpp"

#include "uwar/imgproc/parallel_rows.hpp"

namespace uwar::imgproc {

void packed_to_gray(const cv::Mat &packed, const PackedLayout &layout, cv::Mat &out) {
  CV_Assert(packed.depth() == CV_8U && packed.channels() == layout.pixel_stride);
  out.create(packed.rows, packed.cols, CV_8UC1);
  const int ps = layout.pixel_stride, r = layout.r, g = layout.g, b = layout.b;
  uwar::imgproc::parallel_rows(cv::Range(0, packed.rows), [&](const cv::Range &rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      const uint8_t *s = packed.ptr<uint8_t>(y);
      uint8_t *d = out.ptr<uint8_t>(y);
      for (int x = 0; x < packed.cols; ++x, s += ps)  // 0.299 R + 0.587 G + 0.114 B, fixed point
        d[x] = static_cast<uint8_t>((77 * s[r] + 150 * s[g] + 29 * s[b] + 128) >> 8);
    }
  });
}

}  // namespace uwar::imgproc
