#include "uwar/imgproc/morphology.hpp"

#include <algorithm>

#include <opencv2/core/hal/intrin.hpp>

namespace uwar::imgproc {

namespace {
template <typename Pick>
void square_filter(const cv::Mat &src, int r, cv::Mat &dst, cv::Mat &tmp, Pick pick) {
  CV_Assert(src.type() == CV_8UC1 && r >= 0);
  const int W = src.cols, H = src.rows;
  tmp.create(H, W, CV_8UC1);
  dst.create(H, W, CV_8UC1);
  for (int y = 0; y < H; ++y) {  // along rows
    const uint8_t *p = src.ptr<uint8_t>(y);
    uint8_t *t = tmp.ptr<uint8_t>(y);
    for (int x = 0; x < W; ++x) {
      uint8_t v = p[x];
      for (int i = std::max(0, x - r); i <= std::min(W - 1, x + r); ++i) v = pick(v, p[i]);
      t[x] = v;
    }
  }
  for (int y = 0; y < H; ++y) {  // along columns
    uint8_t *out = dst.ptr<uint8_t>(y);
    std::copy(tmp.ptr<uint8_t>(y), tmp.ptr<uint8_t>(y) + W, out);
    for (int i = std::max(0, y - r); i <= std::min(H - 1, y + r); ++i) {
      const uint8_t *t = tmp.ptr<uint8_t>(i);
      for (int x = 0; x < W; ++x) out[x] = pick(out[x], t[x]);
    }
  }
}
}  // namespace

void square_min(const cv::Mat &src, int r, cv::Mat &dst, cv::Mat &tmp) {
  square_filter(src, r, dst, tmp, [](uint8_t a, uint8_t b) { return std::min(a, b); });
}

void square_max(const cv::Mat &src, int r, cv::Mat &dst, cv::Mat &tmp) {
  square_filter(src, r, dst, tmp, [](uint8_t a, uint8_t b) { return std::max(a, b); });
}

void rect_max(const cv::Mat &src, int w, int h, cv::Mat &dst, cv::Mat &tmp) {
  CV_Assert(src.type() == CV_8UC1 && w >= 1 && h >= 1 && dst.data != src.data);
  const int W = src.cols, H = src.rows;
  const int left = w / 2, right = w - 1 - left, up = h / 2, down = h - 1 - up;
  // tmp: rows 0..h-1 a ring for the vertical pass, row h the current source row with
  // `left` and `right` replicated pixels. Horizontal maxima go into dst first.
  if (tmp.rows < h + 1 || tmp.cols < W + w + 16 || tmp.type() != CV_8UC1) tmp.create(h + 1, W + w + 16, CV_8UC1);
  dst.create(H, W, CV_8UC1);
  uint8_t *b = tmp.ptr<uint8_t>(h);
  for (int y = 0; y < H; ++y) {
    const uint8_t *p = src.ptr<uint8_t>(y);
    std::fill(b, b + left, p[0]);
    std::copy(p, p + W, b + left);
    std::fill(b + left + W, b + left + W + right, p[W - 1]);
    uint8_t *o = dst.ptr<uint8_t>(y);
    // Doubling: after the pass for k, b[x] is the maximum of [x, x + 2k); the window w is
    // then two overlapping runs of the largest power of two run <= w: log2(run) + 1 passes.
    const int n = W + w - 1;
    int run = 1;
    for (; 2 * run <= w; run *= 2) {
      const int end = n - run;  // b[x + run] must exist
      int x = 0;
#if CV_SIMD128
      for (; x + 16 <= end; x += 16) cv::v_store(b + x, cv::v_max(cv::v_load(b + x), cv::v_load(b + x + run)));
#endif
      for (; x < end; ++x) b[x] = std::max(b[x], b[x + run]);
    }
    const int q = w - run;
    int x = 0;
#if CV_SIMD128
    for (; x + 16 <= W; x += 16) cv::v_store(o + x, cv::v_max(cv::v_load(b + x), cv::v_load(b + x + q)));
#endif
    for (; x < W; ++x) o[x] = std::max(b[x], b[x + q]);
  }
  if (h == 1) return;
  // Vertical: each output row is the maximum of h horizontal-maxima rows (clamped), which
  // are kept in a ring so that dst can be overwritten in order.
  auto ring = [&](int i) { return tmp.ptr<uint8_t>(i % h); };
  auto hrow = [&](int i) { return std::min(std::max(i, 0), H - 1); };
  // The ring holds rows y - up .. y + down (clamped) of the horizontal maxima; row y + down
  // is copied in before dst row y is overwritten, and every row it needs later is ahead of y.
  for (int i = -up; i < down; ++i) std::copy(dst.ptr<uint8_t>(hrow(i)), dst.ptr<uint8_t>(hrow(i)) + W, ring(i + up));
  for (int y = 0; y < H; ++y) {
    const int in = y + down;
    std::copy(dst.ptr<uint8_t>(hrow(in)), dst.ptr<uint8_t>(hrow(in)) + W, ring(in + up));
    uint8_t *o = dst.ptr<uint8_t>(y);
    // The h ring rows of this output row, in chunks of up to 64 pointers on the stack.
    const uint8_t *rows[64];
    std::copy(ring(y), ring(y) + W, o);
    for (int i0 = 0; i0 < h; i0 += 64) {
      const int n = std::min(64, h - i0);
      for (int i = 0; i < n; ++i) rows[i] = ring(y + i0 + i);
      int x = 0;
#if CV_SIMD128
      for (; x + 16 <= W; x += 16) {
        cv::v_uint8x16 m = cv::v_load(o + x);
        for (int i = 0; i < n; ++i) m = cv::v_max(m, cv::v_load(rows[i] + x));
        cv::v_store(o + x, m);
      }
#endif
      for (; x < W; ++x) {
        uint8_t m = o[x];
        for (int i = 0; i < n; ++i) m = std::max(m, rows[i][x]);
        o[x] = m;
      }
    }
  }
}

}  // namespace uwar::imgproc
