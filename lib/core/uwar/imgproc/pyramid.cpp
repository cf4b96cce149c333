#include "uwar/imgproc/pyramid.hpp"

#include <algorithm>

#include <opencv2/core/hal/intrin.hpp>

#include "uwar/imgproc/parallel_rows.hpp"

// Bit-identity with OpenCV needs each sum in OpenCV's order and no fused multiply-add (the
// build has none: SSE2 baseline, as Debian's OpenCV; -mfma would let the compiler contract).
namespace uwar::imgproc {

namespace {

// Stripes of rows run in parallel, each with its own ring of filtered rows; their number is
// fixed by the thread count so the scratch keeps its size from frame to frame.
int stripes_for(int rows) { return std::max(1, std::min(cv::getNumThreads(), rows / 16)); }

float *stripe_buffers(PyramidScratch &s, int stripes, size_t per_stripe) {
  const size_t need = (size_t) stripes * per_stripe;
  if (s.rows.size() < need) s.rows.resize(need);
  return s.rows.data();
}

inline int reflect101(int i, int n) { return cv::borderInterpolate(i, n, cv::BORDER_REFLECT_101); }

// pyrDown along one row: row[p * cn + c] = 6 s(2p) + 4 (s(2p - 1) + s(2p + 1)) + s(2p - 2) + s(2p + 2)
// (channel c, reflected at both ends) for the dw output pixels. OpenCV's vector loop, which
// sums 6 s + (4 (..) + (s + s)), covers the pixels [1, vec_end); pixel 0 and the rest are its
// scalar code's ((6 s + 4 (..)) + s) + s.
template <int cn>
void down_row(const float *s, int sw, int dw, int vec_end, float *row) {
  auto scalar_pixel = [&](int p) {
    const int i0 = reflect101(2 * p - 2, sw) * cn, i1 = reflect101(2 * p - 1, sw) * cn, i2 = reflect101(2 * p, sw) * cn,
              i3 = reflect101(2 * p + 1, sw) * cn, i4 = reflect101(2 * p + 2, sw) * cn;
    for (int c = 0; c < cn; ++c)
      row[p * cn + c] = s[i2 + c] * 6 + (s[i1 + c] + s[i3 + c]) * 4 + s[i0 + c] + s[i4 + c];
  };
  scalar_pixel(0);
  if (dw == 1) return;
  const cv::v_float32x4 v4 = cv::v_setall_f32(4.f), v6 = cv::v_setall_f32(6.f);
  if (cn == 1) {
    // Four pixels a step; even and odd source columns deinterleaved.
    for (int p = 1; p < vec_end; p += 4) {
      const float *q = s + 2 * p - 2;
      cv::v_float32x4 r0, r1, r2, r3, r4, unused;
      cv::v_load_deinterleave(q, r0, r1);
      cv::v_load_deinterleave(q + 2, r2, r3);
      cv::v_load_deinterleave(q + 3, unused, r4);
      cv::v_store(row + p, r2 * v6 + ((r1 + r3) * v4 + (r0 + r4)));
    }
  } else {
    // One pixel's three channels a step (the fourth lane is overwritten by the next step
    // or by the scalar pixels after the range); taps 2, 3, 4 of a pixel are taps 0, 1, 2 of
    // the next.
    if (vec_end > 1) {
      cv::v_float32x4 r0 = cv::v_load(s), r1 = cv::v_load(s + 3), r2 = cv::v_load(s + 6);
      for (int p = 1; p < vec_end; ++p) {
        const float *q = s + 6 * p;
        const cv::v_float32x4 r3 = cv::v_load(q + 3), r4 = cv::v_load(q + 6);
        cv::v_store(row + 3 * p, r2 * v6 + ((r1 + r3) * v4 + (r0 + r4)));
        r0 = r2;
        r1 = r3;
        r2 = r4;
      }
    }
  }
  for (int p = std::max(vec_end, 1); p < dw; ++p) scalar_pixel(p);
}

// The pixels OpenCV 4.6's 128-bit vector loop covers, [1, end): it starts after pixel 0 and
// stops before the last interior pixel width0 = min((sw - 3) / 2 + 1, dw) whose taps all lie
// inside the row, in whole steps of 4 (one channel) or 3 elements (three).
int down_vec_end(int sw, int dw, int cn) {
  const int width0 = std::min((sw - 3) / 2 + 1, dw);
  const int avail = width0 * cn - cn;  // elements after pixel 0 up to width0
  if (avail < 4) return 1;
  const int steps = cn == 1 ? (avail - 4) / 4 + 1 : (avail - 4) / 3 + 1;
  return 1 + (cn == 1 ? 4 * steps : steps);
}

// pyrDown along columns of five filtered rows: vector order on the elements [0, 4 * (n / 4)),
// scalar order after.
void down_col(const float *const r[5], float *dst, int n) {
  const cv::v_float32x4 v4 = cv::v_setall_f32(4.f), scale = cv::v_setall_f32(1.f / 256);
  int x = 0;
  for (; x + 4 <= n; x += 4) {
    const cv::v_float32x4 r0 = cv::v_load(r[0] + x), r1 = cv::v_load(r[1] + x), r2 = cv::v_load(r[2] + x),
                          r3 = cv::v_load(r[3] + x), r4 = cv::v_load(r[4] + x);
    cv::v_store(dst + x, ((r1 + r3 + r2) * v4 + (r0 + r4 + (r2 + r2))) * scale);
  }
  for (; x < n; ++x) dst[x] = (r[2][x] * 6 + (r[1][x] + r[3][x]) * 4 + r[0][x] + r[4][x]) * (1.f / 256);
}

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

void pyr_down(const cv::Mat &src, cv::Mat &dst, PyramidScratch &scratch) {
  CV_Assert((src.type() == CV_32FC1 || src.type() == CV_32FC3) && !src.empty() && dst.data != src.data);
  const int cn = src.channels(), sw = src.cols, sh = src.rows;
  const int dw = (sw + 1) / 2, dh = (sh + 1) / 2;
  dst.create(dh, dw, src.type());
  const int n = dw * cn, vec_end = down_vec_end(sw, dw, cn);
  const size_t step = (size_t) n + 4;  // the three-channel loop stores one lane past a pixel
  const int stripes = stripes_for(dh);
  float *buf = stripe_buffers(scratch, stripes, 5 * step);
  uwar::imgproc::parallel_rows(cv::Range(0, stripes), [&](const cv::Range &range) {
    for (int i = range.start; i < range.end; ++i) {
      const int y0 = dh * i / stripes, y1 = dh * (i + 1) / stripes;
      float *ring = buf + (size_t) i * 5 * step;
      const int first = 2 * y0 - 2;  // the source rows filtered so far: [first, next)
      int next = first;
      for (int y = y0; y < y1; ++y) {
        for (; next <= 2 * y + 2; ++next) {
          const float *s = src.ptr<float>(reflect101(next, sh));
          float *row = ring + (size_t) ((next - first) % 5) * step;
          if (cn == 1) down_row<1>(s, sw, dw, vec_end, row);
          else down_row<3>(s, sw, dw, vec_end, row);
        }
        const float *r[5];
        for (int k = 0; k < 5; ++k) r[k] = ring + (size_t) ((2 * y - 2 + k - first) % 5) * step;
        down_col(r, dst.ptr<float>(y), n);
      }
    }
  }, stripes);
}

void pyr_up(const cv::Mat &src, cv::Size size, cv::Mat &dst, PyramidScratch &scratch) {
  CV_Assert((src.type() == CV_32FC1 || src.type() == CV_32FC3) && !src.empty() && dst.data != src.data);
  const int cn = src.channels(), sw = src.cols, sh = src.rows, dw = size.width, dh = size.height;
  CV_Assert(std::abs(dw - 2 * sw) == dw % 2 && std::abs(dh - 2 * sh) == dh % 2);
  dst.create(dh, dw, src.type());
  const int n = dw * cn;
  const size_t step = (size_t) (2 * sw + 1) * cn;
  const int stripes = stripes_for(sh);
  float *buf = stripe_buffers(scratch, stripes, 3 * step);
  uwar::imgproc::parallel_rows(cv::Range(0, stripes), [&](const cv::Range &range) {
    for (int i = range.start; i < range.end; ++i) {
      const int y0 = sh * i / stripes, y1 = sh * (i + 1) / stripes;
      float *ring = buf + (size_t) i * 3 * step;
      const int first = y0 - 1;
      int next = first;
      for (int y = y0; y < y1; ++y) {
        for (; next <= y + 1; ++next) {
          // OpenCV's source row for ring row sy: reflect101(2 sy, 2 sh) / 2, so row -1 is row 1
          // and row sh is row sh - 1.
          const float *s = src.ptr<float>(reflect101(2 * next, 2 * sh) / 2);
          float *row = ring + (size_t) ((next - first) % 3) * step;
          if (cn == 1) up_row<1>(s, sw, dw, row);
          else up_row<3>(s, sw, dw, row);
        }
        const float *r0 = ring + (size_t) ((y - 1 - first) % 3) * step, *r1 = ring + (size_t) ((y - first) % 3) * step,
                    *r2 = ring + (size_t) ((y + 1 - first) % 3) * step;
        // An odd height one short of 2 sh: the last source row gives only its even row.
        float *odd = 2 * y + 1 < dh ? dst.ptr<float>(2 * y + 1) : nullptr;
        up_col(r0, r1, r2, dst.ptr<float>(2 * y), odd, n);
      }
    }
  }, stripes);
  // One row more than 2 sh: OpenCV copies row 2 sh - 2 into it.
  if (dh > 2 * sh) std::copy_n(dst.ptr<float>(2 * sh - 2), n, dst.ptr<float>(2 * sh));
}

PyrUpRows::PyrUpRows(const cv::Mat &src, cv::Size size, float *buf)
    : src_(src), dw_(size.width), dh_(size.height), step_(row_step(src)), ring_(buf) {
  CV_Assert((src.type() == CV_32FC1 || src.type() == CV_32FC3) && !src.empty());
  CV_Assert(std::abs(dw_ - 2 * src.cols) == dw_ % 2 && std::abs(dh_ - 2 * src.rows) == dh_ % 2);
}

void PyrUpRows::row(int y, float *out) {
  const int sh = src_.rows, sw = src_.cols, cn = src_.channels(), n = dw_ * cn;
  CV_DbgAssert(y >= 0 && y < dh_);
  if (y == 2 * sh) y = 2 * sh - 2;  // the extra row of an odd height, as pyr_up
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
