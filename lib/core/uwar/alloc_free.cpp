#include "uwar/alloc_free.hpp"

#include <algorithm>
#include <cfloat>
#include <cmath>

#include <opencv2/core/hal/intrin.hpp>

#include "uwar/parallel_rows.hpp"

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

void box_mean_f32(const cv::Mat &src, int r, int border, cv::Mat &dst, BoxMeanF32Scratch &sc) {
  CV_Assert(src.type() == CV_32FC1 && !src.empty() && r >= 0 && dst.data != src.data &&
            (border == cv::BORDER_REFLECT || border == cv::BORDER_REPLICATE));
  const int W = src.cols, H = src.rows, k = 2 * r + 1, BW = W + 2 * r;
  if (sc.w != W || sc.h != H || sc.r != r || sc.border != border) {
    sc.xmap.resize(BW);
    sc.ymap.resize(H + 2 * r);
    for (int i = 0; i < BW; ++i) sc.xmap[i] = cv::borderInterpolate(i - r, W, border);
    for (int i = 0; i < H + 2 * r; ++i) sc.ymap[i] = cv::borderInterpolate(i - r, H, border);
    sc.colsum.resize(BW);
    sc.w = W, sc.h = H, sc.r = r, sc.border = border;
  }
  dst.create(H, W, CV_32FC1);
  const double scale = 1.0 / ((double) k * k);
  double *col = sc.colsum.data();
  const int *xmap = sc.xmap.data(), *ymap = sc.ymap.data();
  // Column sums of the first output row's k bordered rows; then each row slides them by one.
  std::fill(col, col + BW, 0.0);
  for (int i = 0; i < k; ++i) {
    const float *row = src.ptr<float>(ymap[i]);
    for (int x = 0; x < BW; ++x) col[x] += row[xmap[x]];
  }
  // The horizontal running sum is a chain of dependent adds; four chains over four parts
  // of the row run side by side (each starts its own window).
  const int parts = W >= 64 ? 4 : 1, part = (W + parts - 1) / parts;
  for (int y = 0; y < H; ++y) {
    if (y > 0) {
      const float *add = src.ptr<float>(ymap[y + 2 * r]), *sub = src.ptr<float>(ymap[y - 1]);
      double *mid = col + r;
      for (int x = 0; x < W; ++x) mid[x] += (double) add[x] - (double) sub[x];
      for (int x = 0; x < r; ++x) col[x] += (double) add[xmap[x]] - (double) sub[xmap[x]];
      for (int x = r + W; x < BW; ++x) col[x] += (double) add[xmap[x]] - (double) sub[xmap[x]];
    }
    float *out = dst.ptr<float>(y);
    double s[4] = {0, 0, 0, 0};
    int x0[4], x1[4];
    for (int q = 0; q < parts; ++q) {
      x0[q] = std::min(W, q * part);
      x1[q] = std::min(W, x0[q] + part);
      for (int i = 0; i < k; ++i) s[q] += col[x0[q] + i];
    }
    if (parts == 4) {
      // Output x covers bordered columns x .. x + 2r.
      for (int d = 0; d < part; ++d) {
        for (int q = 0; q < 4; ++q) {
          const int x = x0[q] + d;
          if (x >= x1[q]) continue;
          out[x] = (float) (s[q] * scale);
          if (x + 1 < W) s[q] += col[x + k] - col[x];
        }
      }
    } else {
      for (int x = 0; x < W; ++x) {
        out[x] = (float) (s[0] * scale);
        if (x + 1 < W) s[0] += col[x + k] - col[x];
      }
    }
  }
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

void laplacian4(const cv::Mat &src, cv::Mat &dst) {
  CV_Assert(src.type() == CV_8UC1 && !src.empty() && dst.data != src.data);
  const int W = src.cols, H = src.rows;
  dst.create(H, W, CV_16SC1);
  parallel_rows(cv::Range(0, H), [&](const cv::Range &r) {
    for (int y = r.start; y < r.end; ++y) {
      const uint8_t *up = src.ptr<uint8_t>(std::max(y - 1, 0)), *mid = src.ptr<uint8_t>(y),
                    *down = src.ptr<uint8_t>(std::min(y + 1, H - 1));
      int16_t *out = dst.ptr<int16_t>(y);
      auto at = [&](int x) {
        const int l = mid[std::max(x - 1, 0)], rr = mid[std::min(x + 1, W - 1)];
        out[x] = (int16_t) (up[x] + down[x] + l + rr - 4 * mid[x]);
      };
      at(0);
      int x = 1;
#if CV_SIMD128
      // Eight pixels a step in 16 bits (|value| <= 1020).
      for (; x + 9 <= W; x += 8) {
        const cv::v_int16x8 s = cv::v_reinterpret_as_s16(cv::v_load_expand(up + x) + cv::v_load_expand(down + x) +
                                                         cv::v_load_expand(mid + x - 1) + cv::v_load_expand(mid + x + 1));
        const cv::v_int16x8 c = cv::v_reinterpret_as_s16(cv::v_load_expand(mid + x));
        cv::v_store(out + x, s - (c << 2));
      }
#endif
      for (; x < W; ++x) at(x);
    }
  });
}

void gaussian5x5(const cv::Mat &src, cv::Mat &dst, std::vector<uint16_t> &colsum) {
  CV_Assert(src.type() == CV_8UC3 && !src.empty() && dst.data != src.data);
  const int W = src.cols, H = src.rows, n = 3 * W;
  dst.create(H, W, CV_8UC3);
  // Rows in stripes, each with its own row of column sums (2 pixels of padding each side).
  const int stripes = std::max(1, std::min(cv::getNumThreads(), H / 16));
  const size_t step = (size_t) n + 12;
  if (colsum.size() < stripes * step) colsum.resize(stripes * step);
  parallel_rows(cv::Range(0, stripes), [&](const cv::Range &range) {
    for (int i = range.start; i < range.end; ++i) {
      uint16_t *v = colsum.data() + i * step + 6;
      for (int y = H * i / stripes; y < H * (i + 1) / stripes; ++y) {
        const uint8_t *r0 = src.ptr<uint8_t>(clamp_index(y - 2, H)), *r1 = src.ptr<uint8_t>(clamp_index(y - 1, H)),
                      *r2 = src.ptr<uint8_t>(y), *r3 = src.ptr<uint8_t>(clamp_index(y + 1, H)),
                      *r4 = src.ptr<uint8_t>(clamp_index(y + 2, H));
        // Down the columns: r0 + 4 (r1 + r3) + 6 r2 + r4 <= 4080.
        int x = 0;
#if CV_SIMD128
        for (; x + 16 <= n; x += 16) {
          cv::v_uint16x8 a[5][2];
          const uint8_t *rows[5] = {r0, r1, r2, r3, r4};
          for (int k = 0; k < 5; ++k) cv::v_expand(cv::v_load(rows[k] + x), a[k][0], a[k][1]);
          for (int h = 0; h < 2; ++h) {
            const cv::v_uint16x8 c = a[2][h];
            cv::v_store(v + x + 8 * h, a[0][h] + a[4][h] + ((a[1][h] + a[3][h] + c) << 2) + (c << 1));
          }
        }
#endif
        for (; x < n; ++x) v[x] = (uint16_t) (r0[x] + r4[x] + 4 * (r1[x] + r3[x]) + 6 * r2[x]);
        for (int c = 0; c < 3; ++c) {
          v[c - 6] = v[c - 3] = v[c];
          v[n + c] = v[n + 3 + c] = v[n - 3 + c];
        }
        // Along the row, same weights 3 elements apart; the sum <= 65280 stays in 16 bits.
        uint8_t *out = dst.ptr<uint8_t>(y);
        x = 0;
#if CV_SIMD128
        for (; x + 16 <= n; x += 16) {
          cv::v_uint16x8 q[2];
          for (int h = 0; h < 2; ++h) {
            const uint16_t *p = v + x + 8 * h;
            const cv::v_uint16x8 c = cv::v_load(p);
            q[h] = cv::v_load(p - 6) + cv::v_load(p + 6) + ((cv::v_load(p - 3) + cv::v_load(p + 3) + c) << 2) + (c << 1);
          }
          cv::v_store(out + x, cv::v_rshr_pack<8>(q[0], q[1]));  // (sum + 128) >> 8
        }
#endif
        for (; x < n; ++x)
          out[x] = (uint8_t) ((v[x - 6] + v[x + 6] + 4 * (v[x - 3] + v[x + 3]) + 6 * v[x] + 128) >> 8);
      }
    }
  }, stripes);
}

}  // namespace uwar
