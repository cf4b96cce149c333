#include "uwar/alloc_free.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>

#include <opencv2/core/hal/intrin.hpp>

namespace uwar {

namespace {
inline int clamp_index(int i, int n) { return i < 0 ? 0 : i >= n ? n - 1 : i; }
}  // namespace

void box_mean(const cv::Mat &src, int k, cv::Mat &dst, std::vector<int> &scratch) {
  // (k up to 2049 keeps 2 * sum + area within int; not in place: rows are read after others are written)
  CV_Assert(src.type() == CV_8UC1 && k >= 1 && k % 2 == 1 && k <= 2049 && dst.data != src.data);
  const int W = src.cols, H = src.rows, r = k / 2, area = k * k, pad = r + 1;
  dst.create(H, W, CV_8UC1);
  // scratch: column sums of the k rows around the current one, replicated pad columns
  // beyond each edge.
  scratch.assign((size_t) (W + 2 * pad), 0);
  int *col = scratch.data() + pad;
  auto row = [&](int y) { return src.ptr<uint8_t>(clamp_index(y, H)); };
  for (int j = -r; j <= r; ++j) {
    const uint8_t *p = row(j);
    for (int x = 0; x < W; ++x) col[x] += p[x];
  }
  // round(sum / area) as (2 sum + area) / (2 area), truncated: exact in float while the
  // quotient's distance to an integer (>= 1 / (2 area)) exceeds float's error (boxes up to
  // 99 x 99), in double beyond.
  const bool in_float = k <= 99;
  const float inv_f = 1.0f / (2.0f * area);
  const double inv_d = 1.0 / (2.0 * area);
  for (int y = 0; y < H; ++y) {
    for (int i = 1; i <= pad; ++i) {
      col[-i] = col[0];
      col[W - 1 + i] = col[W - 1];
    }
    // Along the row: box[x] = box[x - 1] + col[x + r] - col[x - r - 1], a prefix sum of the
    // differences, done four lanes at a time (a serial sum was twice cv::blur's time).
    uint8_t *out = dst.ptr<uint8_t>(y);
    int s = 0;
    for (int i = -r - 1; i < r; ++i) s += col[i];  // box[-1]
    int x = 0;
#if CV_SIMD128
    if (in_float) {
      const cv::v_int32x4 zero = cv::v_setzero_s32(), varea = cv::v_setall_s32(area);
      const cv::v_float32x4 vinv = cv::v_setall_f32(inv_f);
      cv::v_int32x4 carry = cv::v_setall_s32(s);
      for (; x + 16 <= W; x += 16) {
        cv::v_int32x4 q[4];
        for (int j = 0; j < 4; ++j) {
          cv::v_int32x4 d = cv::v_load(col + x + 4 * j + r) - cv::v_load(col + x + 4 * j - r - 1);
          d = d + cv::v_extract<3>(zero, d);  // prefix sum within the four lanes
          d = d + cv::v_extract<2>(zero, d);
          d = d + carry;
          carry = cv::v_broadcast_element<3>(d);
          q[j] = cv::v_trunc(cv::v_cvt_f32(d + d + varea) * vinv);
        }
        cv::v_store(out + x, cv::v_pack_u(cv::v_pack(q[0], q[1]), cv::v_pack(q[2], q[3])));
      }
      s = cv::v_extract_n<3>(carry);
    }
#endif
    for (; x < W; ++x) {
      s += col[x + r] - col[x - r - 1];
      out[x] = in_float ? (uint8_t) (int) ((float) (2 * s + area) * inv_f) : (uint8_t) (int) ((double) (2 * s + area) * inv_d);
    }
    if (y + 1 < H) {
      const uint8_t *add = row(y + 1 + r), *sub = row(y - r);
      for (int x = 0; x < W; ++x) col[x] += add[x] - sub[x];
    }
  }
}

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

void corner_subpix(const cv::Mat &gray, std::vector<cv::Point2f> &corners, int half, const cv::TermCriteria &criteria,
                   std::vector<float> &patch) {
  CV_Assert(gray.type() == CV_8UC1 && half >= 1);
  const int win = 2 * half + 1, pw = win + 2;  // the patch has a 1-pixel frame for the gradients
  const int max_iters = (criteria.type & cv::TermCriteria::MAX_ITER) ? std::min(std::max(criteria.maxCount, 1), 100) : 100;
  double eps = (criteria.type & cv::TermCriteria::EPS) ? std::max(criteria.epsilon, 0.0) : 0.0;
  eps *= eps;
  patch.resize((size_t) pw * pw + (size_t) win * win);
  float *sub = patch.data(), *mask = sub + (size_t) pw * pw;
  for (int i = 0; i < win; ++i) {  // Gaussian weights, as OpenCV's (in float)
    const float y = (float) (i - half) / half, vy = std::exp(-y * y);
    for (int j = 0; j < win; ++j) {
      const float x = (float) (j - half) / half;
      mask[i * win + j] = (float) (vy * std::exp(-x * x));
    }
  }
  const int W = gray.cols, H = gray.rows;
  for (cv::Point2f &corner : corners) {
    const cv::Point2f start = corner;
    cv::Point2f c = corner;
    int iter = 0;
    double err = 0;
    do {
      // The pw x pw patch centred on c, bilinear (getRectSubPix): inside the image with
      // OpenCV's own arithmetic (each pixel's left tap derived from the previous right tap),
      // so the iterations follow OpenCV's to the last bit; at the edges with replicated
      // pixels.
      const float ox = c.x - (pw - 1) * 0.5f, oy = c.y - (pw - 1) * 0.5f;
      const int ix = cvFloor(ox), iy = cvFloor(oy);
      if (ix >= 0 && ix + pw < W && iy >= 0 && iy + pw < H) {
        const float a = std::max(ox - ix, 0.0001f), b = oy - iy;
        const float a12 = a * (1.f - b), a22 = a * b, b1 = 1.f - b, b2 = b;
        const double ratio = (1.0 - a) / a;
        for (int i = 0; i < pw; ++i) {
          const uint8_t *r0 = gray.ptr<uint8_t>(iy + i) + ix, *r1 = gray.ptr<uint8_t>(iy + i + 1) + ix;
          float prev = (1 - a) * (b1 * r0[0] + b2 * r1[0]);
          for (int j = 0; j < pw; ++j) {
            const float t = a12 * r0[j + 1] + a22 * r1[j + 1];
            sub[i * pw + j] = prev + t;
            prev = (float) (t * ratio);
          }
        }
      } else {
        const float a = ox - ix, b = oy - iy;
        const float a11 = (1.f - a) * (1.f - b), a12 = a * (1.f - b), a21 = (1.f - a) * b, a22 = a * b;
        for (int i = 0; i < pw; ++i) {
          const uint8_t *r0 = gray.ptr<uint8_t>(clamp_index(iy + i, H)), *r1 = gray.ptr<uint8_t>(clamp_index(iy + i + 1, H));
          for (int j = 0; j < pw; ++j) {
            const int x0 = clamp_index(ix + j, W), x1 = clamp_index(ix + j + 1, W);
            sub[i * pw + j] = r0[x0] * a11 + r0[x1] * a12 + r1[x0] * a21 + r1[x1] * a22;
          }
        }
      }
      double ga = 0, gb = 0, gc = 0, bb1 = 0, bb2 = 0;
      for (int i = 0, k = 0; i < win; ++i) {
        const float *p = sub + (i + 1) * pw + 1;
        const double py = i - half;
        for (int j = 0; j < win; ++j, ++k) {
          const double m = mask[k];
          const double tgx = p[j + 1] - p[j - 1], tgy = p[j + pw] - p[j - pw];
          const double gxx = tgx * tgx * m, gxy = tgx * tgy * m, gyy = tgy * tgy * m;
          const double px = j - half;
          ga += gxx;
          gb += gxy;
          gc += gyy;
          bb1 += gxx * px + gxy * py;
          bb2 += gxy * px + gyy * py;
        }
      }
      const double det = ga * gc - gb * gb;
      if (std::fabs(det) <= DBL_EPSILON * DBL_EPSILON) break;
      const double s = 1.0 / det;
      const cv::Point2f next((float) (c.x + gc * s * bb1 - gb * s * bb2), (float) (c.y - gb * s * bb1 + ga * s * bb2));
      err = (double) (next.x - c.x) * (next.x - c.x) + (double) (next.y - c.y) * (next.y - c.y);
      c = next;
      if (c.x < 0 || c.x >= W || c.y < 0 || c.y >= H) break;
    } while (++iter < max_iters && err > eps);
    // Too far from where it started: poor convergence, keep the start (as OpenCV does).
    if (std::fabs(c.x - start.x) > half || std::fabs(c.y - start.y) > half) c = start;
    corner = c;
  }
}

}  // namespace uwar
