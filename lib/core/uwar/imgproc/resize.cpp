#include "uwar/imgproc/resize.hpp"

#include <algorithm>

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

namespace uwar::imgproc {

namespace {
// A whole factor on both axes: OpenCV sums each kx x ky block in integers and rounds
// sum * (1 / area) (a float product, round half to even). Rows are summed first (vectorised),
// then each block's column sums; the rounding is a table over the possible sums.
void area_shrink_whole(const cv::Mat &src, int kx, int ky, cv::Mat &dst, AreaResizeScratch &sc) {
  const int W = dst.cols, SW = W * kx, area = kx * ky;
  const float scale = 1.f / (float) area;
  // (Blocks over 4096 pixels round directly: their table would be large.)
  const bool table = area <= 4096;
  if (table && (int) sc.whole_lut.size() != 255 * area + 1) {
    sc.whole_lut.resize(255 * area + 1);
    for (int v = 0; v <= 255 * area; ++v) sc.whole_lut[v] = cv::saturate_cast<uint8_t>((float) v * scale);
  }
  sc.whole_sum.resize(SW);
  uint32_t *colsum = sc.whole_sum.data();
  const uint8_t *lut = sc.whole_lut.data();
  for (int y = 0; y < dst.rows; ++y) {
    std::fill(colsum, colsum + SW, 0u);
    for (int r = 0; r < ky; ++r) {
      const uint8_t *row = src.ptr<uint8_t>(y * ky + r);
      int x = 0;
#if CV_SIMD128
      for (; x + 16 <= SW; x += 16) {
        cv::v_uint16x8 l, h;
        cv::v_expand(cv::v_load(row + x), l, h);
        cv::v_uint32x4 l0, l1, h0, h1;
        cv::v_expand(l, l0, l1);
        cv::v_expand(h, h0, h1);
        cv::v_store(colsum + x, cv::v_load(colsum + x) + l0);
        cv::v_store(colsum + x + 4, cv::v_load(colsum + x + 4) + l1);
        cv::v_store(colsum + x + 8, cv::v_load(colsum + x + 8) + h0);
        cv::v_store(colsum + x + 12, cv::v_load(colsum + x + 12) + h1);
      }
#endif
      for (; x < SW; ++x) colsum[x] += row[x];
    }
    uint8_t *out = dst.ptr<uint8_t>(y);
    if (kx == 3 && table) {
      for (int x = 0; x < W; ++x) out[x] = lut[colsum[3 * x] + colsum[3 * x + 1] + colsum[3 * x + 2]];
    } else {
      for (int x = 0; x < W; ++x) {
        uint32_t v = 0;
        for (int k = 0; k < kx; ++k) v += colsum[x * kx + k];
        out[x] = table ? lut[v] : cv::saturate_cast<uint8_t>((float) v * scale);
      }
    }
  }
}
}  // namespace

void area_resize(const cv::Mat &src, cv::Size size, cv::Mat &dst, AreaResizeScratch &sc) {
  CV_Assert(src.type() == CV_8UC1 && size.width > 0 && size.height > 0 && size.width <= src.cols && size.height <= src.rows);
  const bool whole = src.cols % size.width == 0 && src.rows % size.height == 0;
  const int kx = src.cols / size.width, ky = src.rows / size.height;
  if (!whole || kx * ky <= 4) {  // OpenCV is as fast (halving: its own vectorised path)
    cv::resize(src, dst, size, 0, 0, cv::INTER_AREA);
    return;
  }
  dst.create(size, CV_8UC1);
  area_shrink_whole(src, kx, ky, dst, sc);
}

}  // namespace uwar::imgproc
