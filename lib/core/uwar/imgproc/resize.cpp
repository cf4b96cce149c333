#include "uwar/imgproc/resize.hpp"

#include <algorithm>

#include <opencv2/core/hal/intrin.hpp>

namespace uwar::imgproc {

void halve_area(const cv::Mat &src, cv::Mat &dst) {
  CV_Assert(src.type() == CV_8UC1 && src.cols % 2 == 0 && src.rows % 2 == 0);
  dst.create(src.rows / 2, src.cols / 2, CV_8UC1);
  for (int y = 0; y < dst.rows; ++y) {
    const uint8_t *a = src.ptr<uint8_t>(2 * y), *b = src.ptr<uint8_t>(2 * y + 1);
    uint8_t *out = dst.ptr<uint8_t>(y);
    int x = 0;
#if CV_SIMD128
    const cv::v_uint16x8 two = cv::v_setall_u16(2), low = cv::v_setall_u16(0xFF);
    for (; x + 16 <= dst.cols; x += 16) {
      // Each 16-bit lane holds a horizontal pair: its low byte plus its high byte.
      const cv::v_uint16x8 a0 = cv::v_reinterpret_as_u16(cv::v_load(a + 2 * x)), a1 = cv::v_reinterpret_as_u16(cv::v_load(a + 2 * x + 16));
      const cv::v_uint16x8 b0 = cv::v_reinterpret_as_u16(cv::v_load(b + 2 * x)), b1 = cv::v_reinterpret_as_u16(cv::v_load(b + 2 * x + 16));
      const cv::v_uint16x8 lo = ((a0 & low) + (a0 >> 8) + (b0 & low) + (b0 >> 8) + two) >> 2;
      const cv::v_uint16x8 hi = ((a1 & low) + (a1 >> 8) + (b1 & low) + (b1 >> 8) + two) >> 2;
      cv::v_store(out + x, cv::v_pack(lo, hi));
    }
#endif
    for (; x < dst.cols; ++x) out[x] = (uint8_t) ((a[2 * x] + a[2 * x + 1] + b[2 * x] + b[2 * x + 1] + 2) >> 2);
  }
}

namespace {
// The taps of each destination pixel along one axis: the source pixels its cell covers and
// the share of each (as OpenCV's computeResizeAreaTab).
void area_taps(int ssize, int dsize, double scale, std::vector<AreaResizeScratch::Tap> &tab) {
  tab.clear();
  for (int d = 0; d < dsize; ++d) {
    const double f1 = d * scale, f2 = f1 + scale;
    const double cell = std::min(scale, ssize - f1);
    int s1 = cvCeil(f1), s2 = cvFloor(f2);
    s2 = std::min(s2, ssize - 1);
    s1 = std::min(s1, s2);
    if (s1 - f1 > 1e-3) tab.push_back({d, s1 - 1, (float) ((s1 - f1) / cell)});
    for (int s = s1; s < s2; ++s) tab.push_back({d, s, (float) (1.0 / cell)});
    if (f2 - s2 > 1e-3) tab.push_back({d, s2, (float) (std::min(std::min(f2 - s2, 1.0), cell) / cell)});
  }
}
}  // namespace

namespace {
// A whole factor on both axes: OpenCV sums each kx x ky block in integers and rounds
// sum * (1 / area) (a float product, round half to even) -- not the float taps of the
// general case, and not halve_area's (sum + 2) >> 2. Rows are summed first (vectorised),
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
  if (src.cols % size.width == 0 && src.rows % size.height == 0) {
    const int kx = src.cols / size.width, ky = src.rows / size.height;
    if (kx == 1 && ky == 1) {
      src.copyTo(dst);
    } else if (kx == 2 && ky == 2) {
      halve_area(src, dst);
    } else {
      dst.create(size, CV_8UC1);
      area_shrink_whole(src, kx, ky, dst, sc);
    }
    return;
  }
  if (sc.from != src.size() || sc.to != size) {
    area_taps(src.cols, size.width, (double) src.cols / size.width, sc.xtab);
    area_taps(src.rows, size.height, (double) src.rows / size.height, sc.ytab);
    sc.buf.assign(size.width, 0.f);
    sc.sum.assign(size.width, 0.f);
    sc.from = src.size();
    sc.to = size;
  }
  dst.create(size, CV_8UC1);
  float *buf = sc.buf.data(), *sum = sc.sum.data();
  const int W = size.width;
  std::fill(sum, sum + W, 0.f);
  int prev_dy = sc.ytab.empty() ? 0 : sc.ytab[0].di;
  for (const AreaResizeScratch::Tap &ty : sc.ytab) {
    const uint8_t *row = src.ptr<uint8_t>(ty.si);
    std::fill(buf, buf + W, 0.f);
    for (const AreaResizeScratch::Tap &tx : sc.xtab) buf[tx.di] += row[tx.si] * tx.alpha;
    const float beta = ty.alpha;
    if (ty.di != prev_dy) {  // the previous destination row is complete
      uint8_t *out = dst.ptr<uint8_t>(prev_dy);
      for (int x = 0; x < W; ++x) {
        out[x] = cv::saturate_cast<uint8_t>(sum[x]);
        sum[x] = beta * buf[x];
      }
      prev_dy = ty.di;
    } else {
      for (int x = 0; x < W; ++x) sum[x] += beta * buf[x];
    }
  }
  uint8_t *out = dst.ptr<uint8_t>(prev_dy);
  for (int x = 0; x < W; ++x) out[x] = cv::saturate_cast<uint8_t>(sum[x]);
}

}  // namespace uwar::imgproc
