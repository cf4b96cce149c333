#include "uwar/imgproc/clahe.hpp"

#include <algorithm>
#include <string>

#include <opencv2/core/hal/intrin.hpp>

#include "uwar/marker.hpp"
#include "uwar/error.hpp"

// Bit-identity with OpenCV rests on doing its float operations in its order: the weights as
// x * (1 / tile) - 0.5 and their floor, the blend as (a * xa1 + b * xa) * ya1 + (c * xa1 +
// d * xa) * ya, rounded half to even. Built without FMA (x86-64 baseline), nothing is fused;
// tests/test_enhancers.cpp (Clahe.*) compares with OpenCV on every path.

namespace uwar::imgproc {

namespace {

// cv::borderInterpolate(p, len, BORDER_REFLECT_101), which copyMakeBorder uses: reflections
// repeat while the pad is wider than the image, and a single pixel reflects onto itself.
int reflect_101(int p, int len) {
  if (len == 1) return 0;
  while ((unsigned) p >= (unsigned) len) p = p < 0 ? -p : 2 * len - 2 - p;
  return p;
}

inline void count(const uint8_t *p, int n, int *hist) {
  int x = 0;
  for (; x + 4 <= n; x += 4) {
    hist[p[x]]++;
    hist[p[x + 1]]++;
    hist[p[x + 2]]++;
    hist[p[x + 3]]++;
  }
  for (; x < n; ++x) hist[p[x]]++;
}

// OpenCV's clip (excess spread evenly, the remainder one count each residual_step bins from
// bin 0) and the scaled cumulative sum, rounded. The counts are integers, so their order of
// summation does not matter; each LUT entry is the same float product as OpenCV's. hist is
// left zeroed for the next tile row.
void clip_and_lut(int *hist, int clip, float lut_scale, uint8_t *lut) {
  int batch = 0;
  if (clip > 0) {
    int clipped = 0, i = 0;
#if CV_SIMD128
    const cv::v_int32x4 vclip = cv::v_setall_s32(clip), zero = cv::v_setzero_s32();
    cv::v_int32x4 acc = zero;
    for (; i < 256; i += 4) {
      const cv::v_int32x4 h = cv::v_load(hist + i);
      acc += cv::v_max(h - vclip, zero);
      cv::v_store(hist + i, cv::v_min(h, vclip));
    }
    clipped = cv::v_reduce_sum(acc);
#endif
    for (; i < 256; ++i) {
      if (hist[i] > clip) {
        clipped += hist[i] - clip;
        hist[i] = clip;
      }
    }
    batch = clipped / 256;
    int residual = clipped - batch * 256;
    if (residual != 0) {
      const int step = std::max(256 / residual, 1);
      for (int k = 0; k < 256 && residual > 0; k += step, residual--) hist[k]++;
    }
  }
  int i = 0, sum = 0;
#if CV_SIMD128
  const cv::v_int32x4 zero = cv::v_setzero_s32(), vbatch = cv::v_setall_s32(batch);
  const cv::v_float32x4 vscale = cv::v_setall_f32(lut_scale);
  cv::v_int32x4 carry = zero;
  for (; i < 256; i += 16) {
    cv::v_int32x4 r[4];
    for (int j = 0; j < 4; ++j) {
      cv::v_int32x4 s = cv::v_load(hist + i + 4 * j) + vbatch;
      cv::v_store(hist + i + 4 * j, zero);
      s = s + cv::v_extract<3>(zero, s);  // prefix sum within the four lanes
      s = s + cv::v_extract<2>(zero, s);
      s = s + carry;
      carry = cv::v_broadcast_element<3>(s);
      r[j] = cv::v_round(cv::v_cvt_f32(s) * vscale);
    }
    cv::v_store(lut + i, cv::v_pack_u(cv::v_pack(r[0], r[1]), cv::v_pack(r[2], r[3])));
  }
#endif
  for (; i < 256; ++i) {
    sum += hist[i] + batch;
    hist[i] = 0;
    lut[i] = cv::saturate_cast<uint8_t>((float) sum * lut_scale);
  }
}

inline uint8_t blend(uint32_t q, float xa, float xa1, float ya, float ya1) {
  const float a = (float) (q & 0xff), b = (float) ((q >> 8) & 0xff), c = (float) ((q >> 16) & 0xff),
              d = (float) (q >> 24);
  return cv::saturate_cast<uint8_t>((a * xa1 + b * xa) * ya1 + (c * xa1 + d * xa) * ya);
}

// Above this tile area the four LUT bytes of every value are packed once per band of rows
// (one load per pixel instead of four); small tiles have too few pixels per table.
constexpr int kQuadTableMinArea = 1024;

}  // namespace

void Clahe::configure(int width, int height, int tiles_x, int tiles_y) {
  if (width == width_ && height == height_ && tiles_x == tiles_x_ && tiles_y == tiles_y_) return;
  width_ = width;
  height_ = height;
  tiles_x_ = tiles_x;
  tiles_y_ = tiles_y;
  // OpenCV pads by tiles - size % tiles in both directions as soon as one is not a
  // multiple, even the one that is.
  const bool padded = width % tiles_x != 0 || height % tiles_y != 0;
  const int width_padded = padded ? width + tiles_x - width % tiles_x : width;
  const int height_padded = padded ? height + tiles_y - height % tiles_y : height;
  tile_w_ = width_padded / tiles_x;
  tile_h_ = height_padded / tiles_y;

  pad_src_.clear();
  pad_tile_.clear();
  for (int x = width; x < width_padded; ++x) {
    pad_src_.push_back(reflect_101(x, width));
    pad_tile_.push_back(x / tile_w_);
  }

  xa_.resize(width);
  xa1_.resize(width);
  spans_.clear();
  const float inv_tw = 1.0f / tile_w_;
  for (int x = 0; x < width; ++x) {
    const float txf = x * inv_tw - 0.5f;
    const int t1 = cvFloor(txf);
    xa_[x] = txf - t1;
    xa1_[x] = 1.0f - xa_[x];
    const int c1 = std::max(t1, 0), c2 = std::min(t1 + 1, tiles_x - 1);
    if (spans_.empty() || spans_.back().c1 != c1 || spans_.back().c2 != c2)
      spans_.push_back(Span{x, x + 1, c1, c2});
    else
      spans_.back().x1 = x + 1;
  }
  hist_.assign((size_t) tiles_x * 256, 0);  // clip_and_lut leaves it zeroed
  lut_.resize((size_t) tiles_x * tiles_y * 256);
  if (tile_w_ * tile_h_ >= kQuadTableMinArea) quad_table_.resize(spans_.size() * 256);
  row_quads_.resize(width);
}

void Clahe::build_luts(const cv::Mat &y, int clip) {
  const int area = tile_w_ * tile_h_;
  const float lut_scale = 255.0f / area;
  const int npad = (int) pad_src_.size();
  for (int ty = 0; ty < tiles_y_; ++ty) {
    // Row by row across the whole tile row: the image is read in memory order and the
    // tile row's histograms stay in L1.
    for (int yy = ty * tile_h_; yy < (ty + 1) * tile_h_; ++yy) {
      const uint8_t *row = y.ptr<uint8_t>(yy < height_ ? yy : reflect_101(yy, height_));
      for (int tx = 0; tx < tiles_x_; ++tx) {
        const int x0 = tx * tile_w_;
        if (x0 >= width_) break;
        count(row + x0, std::min(x0 + tile_w_, width_) - x0, &hist_[(size_t) tx * 256]);
      }
      for (int k = 0; k < npad; ++k) hist_[(size_t) pad_tile_[k] * 256 + row[pad_src_[k]]]++;
    }
    for (int tx = 0; tx < tiles_x_; ++tx)
      clip_and_lut(&hist_[(size_t) tx * 256], clip, lut_scale, &lut_[((size_t) ty * tiles_x_ + tx) * 256]);
  }
}

void Clahe::interpolate(cv::Mat &y) {
  const bool tables = tile_w_ * tile_h_ >= kQuadTableMinArea;
  const float inv_th = 1.0f / tile_h_;
  int band1 = -1, band2 = -1;
  uint32_t *q = row_quads_.data();
  for (int r = 0; r < height_; ++r) {
    const float tyf = r * inv_th - 0.5f;
    int ty1 = cvFloor(tyf);
    const float ya = tyf - ty1, ya1 = 1.0f - ya;
    const int ty2 = std::min(ty1 + 1, tiles_y_ - 1);
    ty1 = std::max(ty1, 0);
    const uint8_t *plane1 = &lut_[(size_t) ty1 * tiles_x_ * 256], *plane2 = &lut_[(size_t) ty2 * tiles_x_ * 256];
    uint8_t *row = y.ptr<uint8_t>(r);

    // Gather: per pixel its value in the four LUTs it blends, packed a | b << 8 | c << 16 | d << 24.
    if (tables && (ty1 != band1 || ty2 != band2)) {
      band1 = ty1;
      band2 = ty2;
      for (size_t s = 0; s < spans_.size(); ++s) {
        const uint8_t *a = plane1 + spans_[s].c1 * 256, *b = plane1 + spans_[s].c2 * 256,
                      *c = plane2 + spans_[s].c1 * 256, *d = plane2 + spans_[s].c2 * 256;
        uint32_t *t = &quad_table_[s * 256];
        for (int v = 0; v < 256; ++v)
          t[v] = (uint32_t) a[v] | (uint32_t) b[v] << 8 | (uint32_t) c[v] << 16 | (uint32_t) d[v] << 24;
      }
    }
    for (size_t s = 0; s < spans_.size(); ++s) {
      const int x0 = spans_[s].x0, x1 = spans_[s].x1;
      if (tables) {
        const uint32_t *t = &quad_table_[s * 256];
        for (int x = x0; x < x1; ++x) q[x] = t[row[x]];
      } else {
        const uint8_t *a = plane1 + spans_[s].c1 * 256, *b = plane1 + spans_[s].c2 * 256,
                      *c = plane2 + spans_[s].c1 * 256, *d = plane2 + spans_[s].c2 * 256;
        for (int x = x0; x < x1; ++x) {
          const int v = row[x];
          q[x] = (uint32_t) a[v] | (uint32_t) b[v] << 8 | (uint32_t) c[v] << 16 | (uint32_t) d[v] << 24;
        }
      }
    }

    // Blend, 16 pixels at a time.
    int x = 0;
#if CV_SIMD128
    const cv::v_float32x4 vya = cv::v_setall_f32(ya), vya1 = cv::v_setall_f32(ya1);
    const cv::v_uint32x4 low = cv::v_setall_u32(0xff);
    for (; x + 16 <= width_; x += 16) {
      cv::v_int32x4 res[4];
      for (int j = 0; j < 4; ++j) {
        const cv::v_uint32x4 w = cv::v_load(q + x + 4 * j);
        const cv::v_float32x4 a = cv::v_cvt_f32(cv::v_reinterpret_as_s32(w & low)),
                              b = cv::v_cvt_f32(cv::v_reinterpret_as_s32((w >> 8) & low)),
                              c = cv::v_cvt_f32(cv::v_reinterpret_as_s32((w >> 16) & low)),
                              d = cv::v_cvt_f32(cv::v_reinterpret_as_s32(w >> 24));
        const cv::v_float32x4 xa = cv::v_load(&xa_[x + 4 * j]), xa1 = cv::v_load(&xa1_[x + 4 * j]);
        res[j] = cv::v_round((a * xa1 + b * xa) * vya1 + (c * xa1 + d * xa) * vya);
      }
      cv::v_store(row + x, cv::v_pack_u(cv::v_pack(res[0], res[1]), cv::v_pack(res[2], res[3])));
    }
#endif
    for (; x < width_; ++x) row[x] = blend(q[x], xa_[x], xa1_[x], ya, ya1);
  }
}

void Clahe::apply(cv::Mat &y, double clip_limit, int tiles_x, int tiles_y) {
  const int clip = clahe_bin_limit(y, clip_limit, tiles_x, tiles_y);
  if (y.empty()) return;
  configure(y.cols, y.rows, tiles_x, tiles_y);
  build_luts(y, clip);
  interpolate(y);
}

}  // namespace uwar::imgproc
