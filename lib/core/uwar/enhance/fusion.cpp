#include "uwar/enhance/fusion.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include <opencv2/core/hal/intrin.hpp>

#include "uwar/imgproc/laplacian.hpp"
#include "uwar/imgproc/parallel_rows.hpp"

namespace uwar::enhance {

void gray_world(const cv::Mat &bgr, cv::Mat &out) {
  CV_Assert(bgr.type() == CV_8UC3);
  const cv::Scalar m = cv::mean(bgr);
  const double gray = (m[0] + m[1] + m[2]) / 3.0;
  // One table lookup per byte: cheaper than a float multiply per channel.
  uchar lut_bytes[256 * 3];  // on the stack: no allocation per frame
  cv::Mat lut(1, 256, CV_8UC3, lut_bytes);
  auto *row = lut.ptr<cv::Vec3b>();
  for (int c = 0; c < 3; ++c) {
    // A channel that is black everywhere cannot be balanced: leave it.
    const double gain = m[c] > 1e-6 ? gray / m[c] : 1.0;
    for (int v = 0; v < 256; ++v) row[v][c] = cv::saturate_cast<uchar>(v * gain);
  }
  cv::LUT(bgr, lut, out);
}

int fusion_levels(cv::Size size, int requested) {
  int levels = 1;
  int side = std::min(size.width, size.height);
  while (levels < requested && side / 2 >= 8) {
    side /= 2;
    ++levels;
  }
  return levels;
}

namespace {
// 16 bytes to 4 x 4 floats.
inline void u8_to_f32(const cv::v_uint8x16 &v, cv::v_float32x4 f[4]) {
  cv::v_uint16x8 h0, h1;
  cv::v_expand(v, h0, h1);
  cv::v_uint32x4 q0, q1, q2, q3;
  cv::v_expand(h0, q0, q1);
  cv::v_expand(h1, q2, q3);
  f[0] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(q0));
  f[1] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(q1));
  f[2] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(q2));
  f[3] = cv::v_cvt_f32(cv::v_reinterpret_as_s32(q3));
}
}  // namespace

void fusion_weight(const cv::Mat &lab8, double exposedness_sigma, cv::Mat &weight,
                   WeightScratch &s) {
  CV_Assert(lab8.type() == CV_8UC3 && exposedness_sigma > 0);
  if (s.lut_sigma != exposedness_sigma) {
    const double k = 1.0 / (2.0 * exposedness_sigma * exposedness_sigma);
    for (int v = 0; v < 256; ++v) {
      const double d = v / 255.0 - 0.5;
      s.exposedness_lut[v] = (float) std::exp(-d * d * k);
    }
    s.lut_sigma = exposedness_sigma;
  }
  cv::extractChannel(lab8, s.luma, 0);
  // cv::Laplacian(luma, CV_16S, ksize 1, BORDER_REPLICATE): the 4-neighbour Laplacian
  // [0 1 0; 1 -4 1; 0 1 0], without OpenCV's per-call filter engine.
  uwar::imgproc::laplacian4(s.luma, s.laplacian);
  // 5x5 binomial blur, as in Achanta et al.'s frequency-tuned saliency.
  cv::GaussianBlur(lab8, s.blurred, {5, 5}, 0, 0, cv::BORDER_REPLICATE | cv::BORDER_ISOLATED);
  const cv::Scalar mean = cv::mean(lab8);
  const float m0 = (float) mean[0], m1 = (float) mean[1], m2 = (float) mean[2];
  weight.create(lab8.size(), CV_32F);
  const float inv255 = 1.0f / 255.0f;
  const float *lut = s.exposedness_lut;
  uwar::imgproc::parallel_rows(cv::Range(0, lab8.rows), [&](const cv::Range &r) {
    const cv::v_float32x4 vm0 = cv::v_setall_f32(m0), vm1 = cv::v_setall_f32(m1),
                          vm2 = cv::v_setall_f32(m2), vinv = cv::v_setall_f32(inv255);
    for (int y = r.start; y < r.end; ++y) {
      const uchar *l = s.luma.ptr<uchar>(y);
      const short *lap = s.laplacian.ptr<short>(y);
      const uchar *b = s.blurred.ptr<uchar>(y);
      float *w = weight.ptr<float>(y);
      int x = 0;
      // 16 pixels at a time, the same operations in the same order as the scalar tail
      // (so bit-identical); the exposedness table lookup stays scalar (no gather).
      for (; x + 16 <= lab8.cols; x += 16) {
        cv::v_uint8x16 c0, c1, c2;
        cv::v_load_deinterleave(b + 3 * x, c0, c1, c2);
        cv::v_float32x4 f0[4], f1[4], f2[4];
        u8_to_f32(c0, f0);
        u8_to_f32(c1, f1);
        u8_to_f32(c2, f2);
        for (int j = 0; j < 4; ++j) {
          const cv::v_float32x4 d0 = f0[j] - vm0, d1 = f1[j] - vm1, d2 = f2[j] - vm2;
          const cv::v_float32x4 sal = cv::v_sqrt(d0 * d0 + d1 * d1 + d2 * d2) * vinv;
          const cv::v_int16x8 lap8 = cv::v_load(lap + x + 8 * (j / 2));
          cv::v_int32x4 l0, l1;
          cv::v_expand(lap8, l0, l1);
          const cv::v_float32x4 lf = cv::v_abs(cv::v_cvt_f32(j % 2 ? l1 : l0));
          cv::v_store(w + x + 4 * j, lf * vinv + sal);
        }
        for (int j = 0; j < 16; ++j) w[x + j] += lut[l[x + j]];
      }
      for (; x < lab8.cols; ++x) {
        const float d0 = b[3 * x] - m0, d1 = b[3 * x + 1] - m1, d2 = b[3 * x + 2] - m2;
        const float saliency = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv255;
        w[x] = std::abs((float) lap[x]) * inv255 + saliency + lut[l[x]];
      }
    }
  });
}

void normalize_weights(std::vector<cv::Mat> &weights) {
  CV_Assert(!weights.empty());
  const float eps = 1e-6f;
  const int n = (int) weights.size();
  const cv::Size size = weights[0].size();
  for (const auto &w : weights) CV_Assert(w.type() == CV_32F && w.size() == size);
  uwar::imgproc::parallel_rows(cv::Range(0, size.height), [&](const cv::Range &r) {
    cv::AutoBuffer<float *, 8> rows(n);  // on the stack for up to 8 inputs: no allocation
    const cv::v_float32x4 veps = cv::v_setall_f32(eps), vsum0 = cv::v_setall_f32(n * eps),
                          one = cv::v_setall_f32(1.0f);
    for (int y = r.start; y < r.end; ++y) {
      for (int k = 0; k < n; ++k) rows[k] = weights[k].ptr<float>(y);
      int x = 0;
      if (n == 2)  // fusion's case, four pixels at a time, same operation order
        for (; x + 4 <= size.width; x += 4) {
          const cv::v_float32x4 a = cv::v_load(rows[0] + x), b = cv::v_load(rows[1] + x);
          const cv::v_float32x4 inv = one / (vsum0 + a + b);
          cv::v_store(rows[0] + x, (a + veps) * inv);
          cv::v_store(rows[1] + x, (b + veps) * inv);
        }
      for (; x < size.width; ++x) {
        float sum = n * eps;
        for (int k = 0; k < n; ++k) sum += rows[k][x];
        const float inv = 1.0f / sum;
        for (int k = 0; k < n; ++k) rows[k][x] = (rows[k][x] + eps) * inv;
      }
    }
  });
}

namespace {

// result (=|+=) w * (g - up), w one channel, the others three.
void accumulate_band(cv::Mat &result, const cv::Mat &w, const cv::Mat &g, const cv::Mat *up,
                     bool first) {
  const int cols = g.cols;
  uwar::imgproc::parallel_rows(cv::Range(0, g.rows), [&](const cv::Range &r) {
    for (int y = r.start; y < r.end; ++y) {
      float *o = result.ptr<float>(y);
      const float *wr = w.ptr<float>(y);
      const float *gr = g.ptr<float>(y);
      const float *ur = up ? up->ptr<float>(y) : nullptr;
      for (int x = 0; x < cols; ++x) {
        const float wx = wr[x];
        for (int c = 0; c < 3; ++c) {
          const int i = 3 * x + c;
          const float v = wx * (ur ? gr[i] - ur[i] : gr[i]);
          o[i] = first ? v : o[i] + v;
        }
      }
    }
  });
}

inline void load_u8_as_f32(const uchar *p, cv::v_float32x4 f[4]) { u8_to_f32(cv::v_load(p), f); }

// One row of a blended band, collapsed: dst = w (g - up_g) + up_r, or w g at the coarsest
// level (up_g and up_r null). n floats; dst may be w (each value is read before it is written).
void band_row(const float *w, const float *g, const float *up_g, const float *up_r, float *dst, int n) {
  int i = 0;
  if (!up_g) {
    for (; i + 4 <= n; i += 4) cv::v_store(dst + i, cv::v_load(w + i) * cv::v_load(g + i));
    for (; i < n; ++i) dst[i] = w[i] * g[i];
    return;
  }
  for (; i + 4 <= n; i += 4)
    cv::v_store(dst + i, cv::v_load(w + i) * (cv::v_load(g + i) - cv::v_load(up_g + i)) + cv::v_load(up_r + i));
  for (; i < n; ++i) dst[i] = w[i] * (g[i] - up_g[i]) + up_r[i];
}

}  // namespace

void PyramidBlender::reserve(cv::Size size, int levels) {
  CV_Assert(levels >= 1);
  diff_.create(size, CV_32FC3);
  gauss_.resize(levels);
  weight_pyr_.resize(levels);
  result_.resize(levels);
  for (int l = 1; l < levels; ++l) {
    size = cv::Size((size.width + 1) / 2, (size.height + 1) / 2);  // cv::pyrDown's size
    gauss_[l].create(size, CV_32FC3);
    weight_pyr_[l].create(size, CV_32F);
    result_[l].create(size, CV_32FC3);
  }
}

void PyramidBlender::blend_pair(const cv::Mat &in0, const cv::Mat &in1, const cv::Mat &w0, int levels,
                                cv::Mat &out) {
  CV_Assert(in0.type() == CV_8UC3 && in1.type() == CV_8UC3 && w0.type() == CV_32F && levels >= 1);
  CV_Assert(in0.size() == in1.size() && in0.size() == w0.size());
  CV_Assert(out.empty() || (out.data != in0.data && out.data != in1.data));
  const cv::Size size = in0.size();
  const int cols3 = 3 * size.width;
  // D = (I0 - I1) / 255: the only image whose pyramid is needed.
  diff_.create(size, CV_32FC3);
  uwar::imgproc::parallel_rows(cv::Range(0, size.height), [&](const cv::Range &r) {
    for (int y = r.start; y < r.end; ++y) {
      const uchar *a = in0.ptr<uchar>(y), *b = in1.ptr<uchar>(y);
      float *d = diff_.ptr<float>(y);
      int i = 0;
      const cv::v_float32x4 k = cv::v_setall_f32(1.0f / 255.0f);
      for (; i + 16 <= cols3; i += 16) {
        cv::v_float32x4 fa[4], fb[4];
        load_u8_as_f32(a + i, fa);
        load_u8_as_f32(b + i, fb);
        for (int j = 0; j < 4; ++j) cv::v_store(d + i + 4 * j, (fa[j] - fb[j]) * k);
      }
      for (; i < cols3; ++i) d[i] = (float) (a[i] - b[i]) * (1.0f / 255.0f);
    }
  });
  gauss_.resize(levels);
  weight_pyr_.resize(levels);
  result_.resize(levels);
  gauss_[0] = diff_;
  weight_pyr_[0] = w0;
  for (int l = 1; l < levels; ++l) {
    cv::pyrDown(gauss_[l - 1], gauss_[l]);
    cv::pyrDown(weight_pyr_[l - 1], weight_pyr_[l]);
  }
  // Coarsest level first, each in one pass over its rows: the band and the collapse,
  //   R_l = G_l{W0} (G_l{D} - expand(G_{l+1}{D})) + expand(R_{l+1}),  R_{L-1} = G{W0} G{D},
  // the same float operations as making them apart; level 0 goes straight into the output,
  // out = I1 + 255 R_0, rounded and saturated as convertTo does. The expanded rows are made
  // as they are used (PyrUpRows): no upsampled image and no R_0 is stored.
  out.create(size, CV_8UC3);
  for (int l = levels - 1; l >= 0; --l) {
    const cv::Mat &g = gauss_[l], &w = weight_pyr_[l];
    const bool coarsest = l == levels - 1;
    if (l > 0) result_[l].create(g.size(), CV_32FC3);
    const int cols = g.cols, n = 3 * cols;
    const int stripes = std::max(1, std::min(cv::getNumThreads(), g.rows / 16));
    const size_t ring_g = coarsest ? 0 : imgproc::PyrUpRows::buffer_size(gauss_[l + 1]),
                 ring_r = coarsest ? 0 : imgproc::PyrUpRows::buffer_size(result_[l + 1]);
    const size_t per_stripe = ring_g + ring_r + 3 * (size_t) n;
    if (band_rows_.size() < stripes * per_stripe) band_rows_.resize(stripes * per_stripe);
    uwar::imgproc::parallel_rows(cv::Range(0, stripes), [&](const cv::Range &range) {
      for (int i = range.start; i < range.end; ++i) {
        float *const buf = band_rows_.data() + i * per_stripe;
        float *const up_g = buf + ring_g + ring_r, *const up_r = up_g + n, *const w3 = up_r + n;
        std::optional<imgproc::PyrUpRows> expand_g, expand_r;
        if (!coarsest) {
          expand_g.emplace(gauss_[l + 1], g.size(), buf);
          expand_r.emplace(result_[l + 1], g.size(), buf + ring_g);
        }
        for (int y = g.rows * i / stripes; y < g.rows * (i + 1) / stripes; ++y) {
          if (!coarsest) {
            expand_g->row(y, up_g);
            expand_r->row(y, up_r);
          }
          const float *wr = w.ptr<float>(y), *gr = g.ptr<float>(y);
          // The weight repeated for the three channels.
          int x = 0;
          for (; x + 4 <= cols; x += 4) {
            const cv::v_float32x4 wx = cv::v_load(wr + x);
            cv::v_store_interleave(w3 + 3 * x, wx, wx, wx);
          }
          for (; x < cols; ++x) w3[3 * x] = w3[3 * x + 1] = w3[3 * x + 2] = wr[x];
          // Levels above 0 are stored; level 0's band is made over w3, then goes to the output.
          float *band = l > 0 ? result_[l].ptr<float>(y) : w3;
          band_row(w3, gr, coarsest ? nullptr : up_g, coarsest ? nullptr : up_r, band, n);
          if (l > 0) continue;
          const uchar *b = in1.ptr<uchar>(y);
          uchar *o = out.ptr<uchar>(y);
          int i3 = 0;
          const cv::v_float32x4 k = cv::v_setall_f32(255.0f);
          for (; i3 + 16 <= n; i3 += 16) {
            cv::v_float32x4 fb[4];
            load_u8_as_f32(b + i3, fb);
            cv::v_int32x4 q[4];
            for (int j = 0; j < 4; ++j)
              q[j] = cv::v_round(fb[j] + k * cv::v_load(band + i3 + 4 * j));  // to nearest even, as cvRound
            // Saturating packs: 32 -> 16 -> 8 bits, as saturate_cast.
            cv::v_store(o + i3, cv::v_pack_u(cv::v_pack(q[0], q[1]), cv::v_pack(q[2], q[3])));
          }
          for (; i3 < n; ++i3) o[i3] = cv::saturate_cast<uchar>(b[i3] + 255.0f * band[i3]);
        }
      }
    }, stripes);
  }
}

void PyramidBlender::blend(const std::vector<cv::Mat> &inputs, const std::vector<cv::Mat> &weights,
                           int levels, cv::Mat &out) {
  CV_Assert(!inputs.empty() && inputs.size() == weights.size() && levels >= 1);
  const cv::Size size = inputs[0].size();
  for (size_t k = 0; k < inputs.size(); ++k)
    CV_Assert(inputs[k].type() == CV_32FC3 && weights[k].type() == CV_32F &&
              inputs[k].size() == size && weights[k].size() == size);
  gauss_.resize(levels);
  weight_pyr_.resize(levels);
  result_.resize(levels);
  up_.resize(levels);
  for (size_t k = 0; k < inputs.size(); ++k) {
    gauss_[0] = inputs[k];
    weight_pyr_[0] = weights[k];
    for (int l = 1; l < levels; ++l) {
      cv::pyrDown(gauss_[l - 1], gauss_[l]);
      cv::pyrDown(weight_pyr_[l - 1], weight_pyr_[l]);
    }
    const bool first = k == 0;
    for (int l = 0; l < levels; ++l) {
      result_[l].create(gauss_[l].size(), CV_32FC3);
      if (l + 1 < levels) {
        // Laplacian band l = G_l - expand(G_{l+1}), blended without storing it.
        cv::pyrUp(gauss_[l + 1], up_[l], gauss_[l].size());
        accumulate_band(result_[l], weight_pyr_[l], gauss_[l], &up_[l], first);
      } else {
        accumulate_band(result_[l], weight_pyr_[l], gauss_[l], nullptr, first);
      }
    }
  }
  // Collapse: expand from the coarsest level and add each band.
  if (levels == 1) {
    result_[0].copyTo(out);
    return;
  }
  for (int l = levels - 2; l >= 1; --l) {
    cv::pyrUp(result_[l + 1], up_[l], result_[l].size());
    result_[l] += up_[l];
  }
  cv::pyrUp(result_[1], up_[0], result_[0].size());
  cv::add(result_[0], up_[0], out);
}

FusionEnhancer::FusionEnhancer(const FusionParams &params) : weights_(2) {
  set_params(params);
}

int FusionEnhancer::bilateral_radius_of(const FusionParams &p) {
  return p.bilateral_radius > 0 ? p.bilateral_radius
                                : std::max(1, (int) std::lround(p.bilateral_sigma_space));
}

void FusionEnhancer::set_params(const FusionParams &params) {
  CV_Assert(params.bilateral_radius >= 0);
  CV_Assert(params.levels >= 1 && params.clahe_tiles >= 1 && params.exposedness_sigma > 0 &&
            params.bilateral_sigma_space > 0 && params.bilateral_sigma_color > 0 &&
            params.clahe_clip_limit > 0);
  params_ = params;
}

void FusionEnhancer::apply(const cv::Mat &bgr, cv::Mat &out) {
  CV_Assert(bgr.type() == CV_8UC3 && !bgr.empty());
  CV_Assert(out.empty() || out.data != bgr.data);
  // A new size: every frame-sized image first, so that cv::bilateralFilter's 6.3 MB bordered
  // copy, allocated and freed in mid-frame, does not sit between them (it made glibc give it a
  // new heap every frame: 1528 page faults per 1080p frame).
  const int levels = fusion_levels(bgr.size(), params_.levels);
  if (bgr.size() != reserved_size_ || levels != reserved_levels_) {
    for (int k = 0; k < 2; ++k) {
      inputs8_[k].create(bgr.size(), CV_8UC3);
      lab8_[k].create(bgr.size(), CV_8UC3);
      weights_[k].create(bgr.size(), CV_32F);
    }
    bilateral_.create(bgr.size(), CV_8UC3);
    lab_l_.create(bgr.size(), CV_8UC1);
    weight_scratch_.reserve(bgr.size());
    blender_.reserve(bgr.size(), levels);
    reserved_size_ = bgr.size();
    reserved_levels_ = levels;
  }
  // Input 1: colour corrected.
  gray_world(bgr, inputs8_[0]);
  // Input 2: denoised, then local contrast on the luminance only (keeps the colours).
  cv::bilateralFilter(inputs8_[0], bilateral_, 2 * bilateral_radius_of(params_) + 1, params_.bilateral_sigma_color,
                      params_.bilateral_sigma_space, cv::BORDER_REPLICATE);
  cv::cvtColor(bilateral_, lab8_[1], cv::COLOR_BGR2Lab);
  cv::extractChannel(lab8_[1], lab_l_, 0);
  clahe_.apply(lab_l_, params_.clahe_clip_limit, params_.clahe_tiles, params_.clahe_tiles);
  cv::insertChannel(lab_l_, lab8_[1], 0);
  cv::cvtColor(lab8_[1], inputs8_[1], cv::COLOR_Lab2BGR);
  // Input 2's weights come from the Lab image it was made from (saves a conversion).
  cv::cvtColor(inputs8_[0], lab8_[0], cv::COLOR_BGR2Lab);
  for (int k = 0; k < 2; ++k)
    fusion_weight(lab8_[k], params_.exposedness_sigma, weights_[k], weight_scratch_);
  normalize_weights(weights_);
  levels_used_ = levels;
  // Two inputs whose weights sum to one: the blend is I1 + collapse(G{W0} L{I0 - I1})
  // (blend_pair), the same image as blend() of both up to float rounding.
  blender_.blend_pair(inputs8_[0], inputs8_[1], weights_[0], levels_used_, out);
}

}  // namespace uwar::enhance
