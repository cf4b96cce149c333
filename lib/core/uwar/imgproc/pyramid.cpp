#include "uwar/imgproc/pyramid.hpp"

#include <algorithm>

#include <opencv2/core/hal/intrin.hpp>

// Bit-identity with OpenCV needs each sum in OpenCV's order and no fused multiply-add (the
// build has none: SSE2 baseline, as Debian's OpenCV; -mfma would let the compiler contract).
namespace uwar::imgproc {

namespace {

inline int reflect101(int i, int n) { return cv::borderInterpolate(i, n, cv::BORDER_REFLECT_101); }

// pyrUp along one row: zeros between the samples, then [1 4 6 4 1] / 8 up to the 1 / 64 of
// the end: even output 2p = s(p - 1) + 6 s(p) + s(p + 1), odd 2p + 1 = 4 (s(p) + s(p + 1)),
// OpenCV's edge terms (6 s0 + 2 s1 at the start, s(n-2) + 7 s(n-1) and 8 s(n-1) at the end).
template <int cn>
void up_row(const float *s, int sw, int dw, float *row) {
  if (sw == 1) {
    for (int c = 0; c < cn; ++c) row[c] = row[cn + c] = row[2 * cn + c] = s[c] * 8;
    return;
  }
  for (int c = 0; c < cn; ++c) {
    row[c] = s[c] * 6 + s[cn + c] * 2;
    row[cn + c] = (s[c] + s[cn + c]) * 4;
    const int e = (sw - 1) * cn + c;
    row[2 * e - c] = s[e - cn] + s[e] * 7;
    row[2 * e - c + cn] = s[e] * 8;
    if (dw > 2 * sw) row[2 * sw * cn + c] = s[e] * 8;
  }
  const cv::v_float32x4 v4 = cv::v_setall_f32(4.f), v6 = cv::v_setall_f32(6.f);
  int p = 1;
  if (cn == 1) {
    for (; p + 4 <= sw - 1; p += 4) {
      const cv::v_float32x4 a = cv::v_load(s + p - 1), b = cv::v_load(s + p), c = cv::v_load(s + p + 1);
      cv::v_store_interleave(row + 2 * p, (a + b * v6) + c, (b + c) * v4);
    }
  } else {
    for (; p + 4 <= sw - 1; p += 4) {
      cv::v_float32x4 a[3], b[3], c[3], lo[3], hi[3];
      cv::v_load_deinterleave(s + 3 * (p - 1), a[0], a[1], a[2]);
      cv::v_load_deinterleave(s + 3 * p, b[0], b[1], b[2]);
      cv::v_load_deinterleave(s + 3 * (p + 1), c[0], c[1], c[2]);
      for (int k = 0; k < 3; ++k) cv::v_zip((a[k] + b[k] * v6) + c[k], (b[k] + c[k]) * v4, lo[k], hi[k]);
      cv::v_store_interleave(row + 6 * p, lo[0], lo[1], lo[2]);
      cv::v_store_interleave(row + 6 * p + 12, hi[0], hi[1], hi[2]);
    }
  }
  for (; p < sw - 1; ++p)
    for (int c = 0; c < cn; ++c) {
      const int e = p * cn + c;
      row[2 * e - c] = s[e - cn] + s[e] * 6 + s[e + cn];
      row[2 * e - c + cn] = (s[e] + s[e + cn]) * 4;
    }
}

// pyrUp along columns: the even output row (r0 + 6 r1 + r2) / 64, the odd one (r1 + r2) / 16.
void up_col(const float *r0, const float *r1, const float *r2, float *even, float *odd, int n) {
  const cv::v_float32x4 v6 = cv::v_setall_f32(6.f), s64 = cv::v_setall_f32(1.f / 64), s16 = cv::v_setall_f32(1.f / 16);
  int x = 0;
  for (; x + 4 <= n; x += 4) {
    const cv::v_float32x4 a = cv::v_load(r0 + x), b = cv::v_load(r1 + x), c = cv::v_load(r2 + x);
    cv::v_store(even + x, ((a + b * v6) + c) * s64);
    if (odd) cv::v_store(odd + x, (b + c) * s16);
  }
  for (; x < n; ++x) {
    even[x] = (r0[x] + r1[x] * 6 + r2[x]) * (1.f / 64);
    if (odd) odd[x] = (r1[x] + r2[x]) * (1.f / 16);
  }
}

// The odd output row alone.
void up_col_odd(const float *r1, const float *r2, float *odd, int n) {
  const cv::v_float32x4 s16 = cv::v_setall_f32(1.f / 16);
  int x = 0;
  for (; x + 4 <= n; x += 4) cv::v_store(odd + x, (cv::v_load(r1 + x) + cv::v_load(r2 + x)) * s16);
  for (; x < n; ++x) odd[x] = (r1[x] + r2[x]) * (1.f / 16);
}

}  // namespace

PyrUpRows::PyrUpRows(const cv::Mat &src, cv::Size size, float *buf)
    : src_(src), dw_(size.width), dh_(size.height), step_(row_step(src)), ring_(buf) {
  CV_Assert((src.type() == CV_32FC1 || src.type() == CV_32FC3) && !src.empty());
  CV_Assert(std::abs(dw_ - 2 * src.cols) == dw_ % 2 && std::abs(dh_ - 2 * src.rows) == dh_ % 2);
}

void PyrUpRows::row(int y, float *out) {
  const int sh = src_.rows, sw = src_.cols, cn = src_.channels(), n = dw_ * cn;
  CV_DbgAssert(y >= 0 && y < dh_);
  if (y == 2 * sh) y = 2 * sh - 2;  // the extra row of an odd height: OpenCV copies row 2 sh - 2
  const int sy = y / 2;
  if (!started_) {
    first_ = next_ = sy - 1;
    started_ = true;
  }
  CV_DbgAssert(sy - 1 >= next_ - 3);
  for (; next_ <= sy + 1; ++next_) {
    const float *s = src_.ptr<float>(reflect101(2 * next_, 2 * sh) / 2);
    float *r = ring_ + (size_t) ((next_ - first_) % 3) * step_;
    if (cn == 1) up_row<1>(s, sw, dw_, r);
    else up_row<3>(s, sw, dw_, r);
  }
  const float *r0 = ring_ + (size_t) ((sy - 1 - first_) % 3) * step_, *r1 = ring_ + (size_t) ((sy - first_) % 3) * step_,
              *r2 = ring_ + (size_t) ((sy + 1 - first_) % 3) * step_;
  if (y % 2 == 0) up_col(r0, r1, r2, out, nullptr, n);
  else up_col_odd(r1, r2, out, n);
}

}  // namespace uwar::imgproc
