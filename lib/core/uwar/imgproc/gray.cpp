#include "uwar/imgproc/gray.hpp"

#include <algorithm>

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

namespace uwar::imgproc {

void LazyLuma::set_plane(const cv::Mat &gray) {
  CV_Assert(gray.type() == CV_8UC1);
  gray_ = gray;
  packed_.release();
  lazy_ = false;
  converted_ = 0;
}

void LazyLuma::set_packed(const cv::Mat &packed, const PackedLayout &layout) {
  CV_Assert(packed.depth() == CV_8U && packed.channels() == layout.pixel_stride);
  packed_ = packed;
  layout_ = layout;
  lazy_ = true;
  if (scratch_.rows != packed.rows || scratch_.cols != packed.cols) scratch_.create(packed.rows, packed.cols, CV_8UC1);
  gray_ = scratch_;
  tiles_x_ = (packed.cols + kTile - 1) / kTile;
  tiles_y_ = (packed.rows + kTile - 1) / kTile;
  done_.assign((size_t) tiles_x_ * tiles_y_, 0);  // capacity kept: no allocation per frame
  converted_ = 0;
}

void LazyLuma::ensure(const cv::Rect &r0) {
  if (!lazy_) return;
  const cv::Rect r = r0 & cv::Rect(0, 0, packed_.cols, packed_.rows);
  if (r.empty()) return;
  const int ps = layout_.pixel_stride, cr = layout_.r, cg = layout_.g, cb = layout_.b;
  const int tx1 = (r.x + r.width - 1) / kTile, ty1 = (r.y + r.height - 1) / kTile;
  for (int ty = r.y / kTile; ty <= ty1; ++ty)
    for (int tx = r.x / kTile; tx <= tx1; ++tx) {
      uint8_t &done = done_[(size_t) ty * tiles_x_ + tx];
      if (done) continue;
      done = 1;
      const int x0 = tx * kTile, x1 = std::min(packed_.cols, x0 + kTile);
      const int y0 = ty * kTile, y1 = std::min(packed_.rows, y0 + kTile);
      for (int y = y0; y < y1; ++y) {
        const uint8_t *s = packed_.ptr<uint8_t>(y) + (size_t) x0 * ps;
        uint8_t *d = gray_.ptr<uint8_t>(y);
        for (int x = x0; x < x1; ++x, s += ps)  // 0.299 R + 0.587 G + 0.114 B, as packed_to_gray
          d[x] = static_cast<uint8_t>((77 * s[cr] + 150 * s[cg] + 29 * s[cb] + 128) >> 8);
      }
      converted_ += (long) (x1 - x0) * (y1 - y0);
    }
}

}  // namespace uwar::imgproc
