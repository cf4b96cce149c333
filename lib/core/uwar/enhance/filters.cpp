#include "uwar/enhance/filters.hpp"

#include <algorithm>

#include <opencv2/core/hal/intrin.hpp>

#include "uwar/imgproc/parallel_rows.hpp"

namespace uwar::enhance {

void gaussian(cv::Mat &y, double sigma, imgproc::GaussianBlur &blur) {
  if (sigma <= 0) return;
  blur.apply(y, sigma);
}

void median(cv::Mat &y, int window, cv::Mat &scratch) {
  CV_Assert(window >= 1 && window % 2 == 1);
  if (window == 1) return;
  y.copyTo(scratch);
  cv::medianBlur(scratch, y, window);
}

void bilateral(cv::Mat &y, double sigma_color, double sigma_space, imgproc::BilateralFilter &filter) {
  if (sigma_color <= 0 || sigma_space <= 0) return;
  filter.apply(y, sigma_color, sigma_space);  // in place: no copy of the frame
}

void equalize(cv::Mat &y) { cv::equalizeHist(y, y); }

void unsharp(cv::Mat &y, double sigma, double weight, imgproc::GaussianBlur &blur, cv::Mat &blurred) {
  if (sigma <= 0 || weight == 0) return;
  blur.apply(y, blurred, sigma);
  cv::addWeighted(y, 1.0 + weight, blurred, -weight, 0.0, y);
}

namespace {

// 16 pixels of a packed row, deinterleaved (channel k = byte k of each pixel).
struct Px16 {
  cv::v_uint8x16 ch[4];
};
template <int PS>
inline void load_px(const uint8_t *p, Px16 &v) {
  if constexpr (PS == 3) cv::v_load_deinterleave(p, v.ch[0], v.ch[1], v.ch[2]);
  else cv::v_load_deinterleave(p, v.ch[0], v.ch[1], v.ch[2], v.ch[3]);
}
template <int PS>
inline void store_px(uint8_t *p, const Px16 &v) {
  if constexpr (PS == 3) cv::v_store_interleave(p, v.ch[0], v.ch[1], v.ch[2]);
  else cv::v_store_interleave(p, v.ch[0], v.ch[1], v.ch[2], v.ch[3]);
}
// Per byte position k of a pixel: its luma weight (77 R, 150 G, 29 B, 0 for padding)
// and whether it is a colour byte. Kept as vectors so no register array is indexed at
// run time (that would go through memory).
struct LayoutVecs {
  cv::v_uint16x8 w[4];
  cv::v_uint8x16 colour[4];  // all ones on R, G, B; zero on the padding/alpha byte
  int wi[4] = {0, 0, 0, 0};
  explicit LayoutVecs(const imgproc::PackedLayout &l) {
    wi[l.r] = 77;
    wi[l.g] = 150;
    wi[l.b] = 29;
    for (int k = 0; k < 4; ++k) {
      w[k] = cv::v_setall_u16((uint16_t) wi[k]);
      colour[k] = cv::v_setall_u8(wi[k] ? 0xff : 0);
    }
  }
};

// (77 R + 150 G + 29 B + 128) >> 8 of lanes 0-7 (half 0) or 8-15 (half 1), in 16 bits:
// at most 256 * 255 + 128, no overflow.
template <int PS>
inline void luma16(const Px16 &v, const LayoutVecs &lv, cv::v_uint16x8 &y0, cv::v_uint16x8 &y1) {
  cv::v_uint16x8 s0 = cv::v_setall_u16(128), s1 = s0;
  for (int k = 0; k < PS; ++k) {
    cv::v_uint16x8 c0, c1;
    cv::v_expand(v.ch[k], c0, c1);
    // Wrapping ops: OpenCV's * and + saturate on 16-bit lanes, which costs (and the sum
    // cannot overflow anyway).
    s0 = cv::v_add_wrap(s0, cv::v_mul_wrap(c0, lv.w[k]));
    s1 = cv::v_add_wrap(s1, cv::v_mul_wrap(c1, lv.w[k]));
  }
  y0 = s0 >> 8;
  y1 = s1 >> 8;
}
inline int luma_scalar(const uint8_t *p, const int *w, int ps) {
  int s = 128;
  for (int k = 0; k < ps; ++k) s += w[k] * p[k];
  return s >> 8;
}

template <int PS>
void luma_rows(const cv::Mat &packed, const imgproc::PackedLayout &l, cv::Mat &y, int row0, int row1) {
  const LayoutVecs lv(l);
  const int cols = packed.cols;
  for (int row = row0; row < row1; ++row) {
    const uint8_t *p = packed.ptr<uint8_t>(row);
    uint8_t *d = y.ptr<uint8_t>(row);
    int x = 0;
    for (; x + 16 <= cols; x += 16) {
      Px16 v;
      load_px<PS>(p + x * PS, v);
      cv::v_uint16x8 y0, y1;
      luma16<PS>(v, lv, y0, y1);
      cv::v_store(d + x, cv::v_pack(y0, y1));
    }
    for (; x < cols; ++x) d[x] = (uint8_t) luma_scalar(p + x * PS, lv.wi, PS);
  }
}

// p = saturate(p + d) on the 16 lanes of one channel, d = new Y - old Y (16-bit).
inline cv::v_uint8x16 add_delta(const cv::v_uint8x16 &c, const cv::v_int16x8 &d0, const cv::v_int16x8 &d1) {
  cv::v_uint16x8 c0, c1;
  cv::v_expand(c, c0, c1);
  return cv::v_pack_u(cv::v_reinterpret_as_s16(c0) + d0, cv::v_reinterpret_as_s16(c1) + d1);
}

template <int PS>
void luma_change_rows(cv::Mat &packed, const imgproc::PackedLayout &l, const cv::Mat &y_new, int row0, int row1) {
  const LayoutVecs lv(l);
  const int cols = packed.cols;
  for (int row = row0; row < row1; ++row) {
    uint8_t *p = packed.ptr<uint8_t>(row);
    const uint8_t *yn = y_new.ptr<uint8_t>(row);
    int x = 0;
    for (; x + 16 <= cols; x += 16) {
      Px16 v;
      load_px<PS>(p + x * PS, v);
      cv::v_uint16x8 y0, y1, n0, n1;
      luma16<PS>(v, lv, y0, y1);
      cv::v_expand(cv::v_load(yn + x), n0, n1);
      const cv::v_int16x8 d0 = cv::v_reinterpret_as_s16(n0) - cv::v_reinterpret_as_s16(y0);
      const cv::v_int16x8 d1 = cv::v_reinterpret_as_s16(n1) - cv::v_reinterpret_as_s16(y1);
      for (int k = 0; k < PS; ++k)  // the padding/alpha byte keeps its value
        v.ch[k] = cv::v_select(lv.colour[k], add_delta(v.ch[k], d0, d1), v.ch[k]);
      store_px<PS>(p + x * PS, v);
    }
    for (; x < cols; ++x) {
      uint8_t *q = p + x * PS;
      const int d = yn[x] - luma_scalar(q, lv.wi, PS);
      q[l.r] = cv::saturate_cast<uint8_t>(q[l.r] + d);
      q[l.g] = cv::saturate_cast<uint8_t>(q[l.g] + d);
      q[l.b] = cv::saturate_cast<uint8_t>(q[l.b] + d);
    }
  }
}

void check_layout(const cv::Mat &packed, const imgproc::PackedLayout &l) {
  CV_Assert(packed.depth() == CV_8U && packed.channels() == l.pixel_stride &&
            (l.pixel_stride == 3 || l.pixel_stride == 4));
  CV_Assert(l.r >= 0 && l.r < l.pixel_stride && l.g >= 0 && l.g < l.pixel_stride && l.b >= 0 &&
            l.b < l.pixel_stride);
}

}  // namespace

void packed_luma(const cv::Mat &packed, const imgproc::PackedLayout &layout, cv::Mat &y) {
  check_layout(packed, layout);
  y.create(packed.rows, packed.cols, CV_8UC1);
  uwar::imgproc::parallel_rows(cv::Range(0, packed.rows), [&](const cv::Range &rows) {
    if (layout.pixel_stride == 3) luma_rows<3>(packed, layout, y, rows.start, rows.end);
    else luma_rows<4>(packed, layout, y, rows.start, rows.end);
  });
}

void apply_luma_change(cv::Mat &packed, const imgproc::PackedLayout &layout, const cv::Mat &y_new) {
  check_layout(packed, layout);
  CV_Assert(y_new.type() == CV_8UC1 && y_new.size() == packed.size());
  uwar::imgproc::parallel_rows(cv::Range(0, packed.rows), [&](const cv::Range &rows) {
    if (layout.pixel_stride == 3) luma_change_rows<3>(packed, layout, y_new, rows.start, rows.end);
    else luma_change_rows<4>(packed, layout, y_new, rows.start, rows.end);
  });
}

}  // namespace uwar::enhance
