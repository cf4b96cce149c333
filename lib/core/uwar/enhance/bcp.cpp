#include "uwar/enhance/bcp.hpp"

#include <algorithm>
#include <array>

#include <opencv2/imgproc.hpp>

#include "uwar/imgproc/box_filter.hpp"
#include "uwar/imgproc/parallel_rows.hpp"

namespace uwar::enhance {

void bright_channel(const cv::Mat &bgr, int window, cv::Mat &out, BrightChannelScratch &scratch) {
  CV_Assert(bgr.type() == CV_8UC3 && window >= 1);
  cv::Mat &channel = scratch.channel;
  channel.create(bgr.size(), CV_8U);
  uwar::imgproc::parallel_rows(cv::Range(0, bgr.rows), [&](const cv::Range &r) {
    for (int y = r.start; y < r.end; ++y) {
      const uchar *p = bgr.ptr<uchar>(y);
      uchar *o = channel.ptr<uchar>(y);
      for (int x = 0; x < bgr.cols; ++x) {
        const uchar b = p[3 * x], g = p[3 * x + 1], red = p[3 * x + 2];
        o[x] = std::max<uchar>(red, std::max<uchar>(255 - g, 255 - b));
      }
    }
  });
  // The window maximum.
  cv::dilate(channel, out, cv::getStructuringElement(cv::MORPH_RECT, {window, window}), {-1, -1}, 1,
             cv::BORDER_REPLICATE);
}

cv::Vec3f estimate_background_light(const cv::Mat &bgr, const cv::Mat &gray, const cv::Mat &bright,
                                    double dark_fraction, int window, BackgroundScratch &s) {
  CV_Assert(bgr.type() == CV_8UC3 && bright.type() == CV_8U && gray.type() == CV_8U &&
            bgr.size() == bright.size() && bgr.size() == gray.size());
  CV_Assert(dark_fraction > 0 && dark_fraction <= 1 && window >= 1 && window % 2 == 1);
  // The level at which the darkest dark_fraction of the bright channel is reached.
  std::array<size_t, 256> hist{};
  for (int y = 0; y < bright.rows; ++y) {
    const uchar *p = bright.ptr<uchar>(y);
    for (int x = 0; x < bright.cols; ++x) ++hist[p[x]];
  }
  const size_t wanted = std::max<size_t>(1, (size_t) (dark_fraction * bright.total() + 0.5));
  int level = 0;
  for (size_t seen = 0; level < 256; ++level) {
    seen += hist[level];
    if (seen >= wanted) break;
  }
  // Local grey variance E[g^2] - E[g]^2 over the window, by two box filters.
  gray.convertTo(s.gray_f, CV_32F);
  cv::multiply(s.gray_f, s.gray_f, s.gray_sq);
  imgproc::box_mean_f32(s.gray_f, window / 2, cv::BORDER_REPLICATE, s.mean, s.box);
  imgproc::box_mean_f32(s.gray_sq, window / 2, cv::BORDER_REPLICATE, s.mean_sq, s.box);
  float best = 0;
  cv::Point at(-1, -1);
  for (int y = 0; y < bgr.rows; ++y) {
    const uchar *j = bright.ptr<uchar>(y);
    const float *m = s.mean.ptr<float>(y), *m2 = s.mean_sq.ptr<float>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      if (j[x] > level) continue;
      const float var = m2[x] - m[x] * m[x];
      if (at.x < 0 || var < best) {
        best = var;
        at = cv::Point(x, y);
      }
    }
  }
  const int r = window / 2;
  const cv::Rect patch = cv::Rect(at.x - r, at.y - r, window, window) & cv::Rect(0, 0, bgr.cols, bgr.rows);
  const cv::Scalar a = cv::mean(bgr(patch));
  return cv::Vec3f((float) a[0] / 255.f, (float) a[1] / 255.f, (float) a[2] / 255.f);
}

void raw_transmittance(const cv::Mat &bright, const cv::Vec3f &a, cv::Mat &t) {
  CV_Assert(bright.type() == CV_8U);
  // A in bright-channel space: red kept, green and blue inverted.
  const float ap[3] = {a[2], 1.f - a[1], 1.f - a[0]};
  // mean_c (J - A'_c) / (1 - A'_c) is affine in J: one table over the 256 levels.
  float alpha = 0, beta = 0;
  for (float v : ap) {
    const float d = std::max(1.f - v, 1e-3f);
    alpha += 1.f / (3.f * d);
    beta -= v / (3.f * d);
  }
  float lut_values[256];  // on the stack: no allocation per frame
  cv::Mat lut(1, 256, CV_32F, lut_values);
  for (int v = 0; v < 256; ++v) lut.at<float>(v) = std::clamp(alpha * (v / 255.f) + beta, 0.f, 1.f);
  cv::LUT(bright, lut, t);
}

void GrayGuidedFilter::apply(const cv::Mat &guide, const cv::Mat &p, int r, double eps, cv::Mat &q) {
  CV_Assert(guide.type() == CV_32F && p.type() == CV_32F && guide.size() == p.size() && r >= 1 && eps > 0);
  CV_Assert(q.empty() || (q.data != guide.data && q.data != p.data));
  // ximgproc's box means: normalised, BORDER_REFLECT (ours: no allocation per call).
  auto mean = [&](const cv::Mat &src, cv::Mat &dst) { imgproc::box_mean_f32(src, r, cv::BORDER_REFLECT, dst, box_); };
  mean(guide, mean_i_);
  mean(p, mean_p_);
  cv::multiply(guide, p, product_);
  mean(product_, corr_ip_);
  cv::multiply(guide, guide, product_);
  mean(product_, corr_ii_);
  // a = cov(I, p) / (var(I) + eps), b = mean(p) - a mean(I), one pass.
  a_.create(p.size(), CV_32F);
  b_.create(p.size(), CV_32F);
  const float e = (float) eps;
  uwar::imgproc::parallel_rows(cv::Range(0, p.rows), [&](const cv::Range &rr) {
    for (int y = rr.start; y < rr.end; ++y) {
      const float *mi = mean_i_.ptr<float>(y), *mp = mean_p_.ptr<float>(y), *cip = corr_ip_.ptr<float>(y),
                  *cii = corr_ii_.ptr<float>(y);
      float *a = a_.ptr<float>(y), *b = b_.ptr<float>(y);
      for (int x = 0; x < p.cols; ++x) {
        const float cov = cip[x] - mi[x] * mp[x], var = cii[x] - mi[x] * mi[x];
        a[x] = cov / (var + e);
        b[x] = mp[x] - a[x] * mi[x];
      }
    }
  });
  mean(a_, mean_a_);
  mean(b_, mean_b_);
  q.create(p.size(), CV_32F);
  uwar::imgproc::parallel_rows(cv::Range(0, p.rows), [&](const cv::Range &rr) {
    for (int y = rr.start; y < rr.end; ++y) {
      const float *ma = mean_a_.ptr<float>(y), *mb = mean_b_.ptr<float>(y), *i = guide.ptr<float>(y);
      float *o = q.ptr<float>(y);
      for (int x = 0; x < p.cols; ++x) o[x] = ma[x] * i[x] + mb[x];
    }
  });
}

BcpEnhancer::BcpEnhancer(const BcpParams &params) { set_params(params); }

void BcpEnhancer::set_params(const BcpParams &params) {
  CV_Assert(params.window >= 1 && params.window % 2 == 1 && params.guide_radius >= 1 && params.guide_eps > 0 &&
            params.t_min > 0 && params.t_min <= 1 && params.dark_fraction > 0 &&
            params.dark_fraction <= 1);
  params_ = params;
}

void BcpEnhancer::apply(const cv::Mat &bgr, cv::Mat &out) {
  CV_Assert(bgr.type() == CV_8UC3 && !bgr.empty());
  CV_Assert(out.empty() || out.data != bgr.data);
  bright_channel(bgr, params_.window, bright_, bright_scratch_);
  cv::cvtColor(bgr, gray_, cv::COLOR_BGR2GRAY);
  background_ = estimate_background_light(bgr, gray_, bright_, params_.dark_fraction,
                                          params_.window, background_scratch_);
  raw_transmittance(bright_, background_, raw_);
  // Guide in [0,1] so that eps means the same at any bit depth.
  gray_.convertTo(guide_, CV_32F, 1.0 / 255.0);
  guided_.apply(guide_, raw_, params_.guide_radius, params_.guide_eps, refined_);
  const float t_min = (float) params_.t_min;
  for (int y = 0; y < refined_.rows; ++y) {
    float *t = refined_.ptr<float>(y);
    for (int x = 0; x < refined_.cols; ++x) t[x] = std::max(std::min(t[x], 1.f), t_min);
  }

  out.create(bgr.size(), CV_8UC3);
  const float a[3] = {background_[0] * 255.f, background_[1] * 255.f, background_[2] * 255.f};
  uwar::imgproc::parallel_rows(cv::Range(0, bgr.rows), [&](const cv::Range &r) {
    for (int y = r.start; y < r.end; ++y) {
      const uchar *p = bgr.ptr<uchar>(y);
      const float *t = refined_.ptr<float>(y);
      uchar *o = out.ptr<uchar>(y);
      for (int x = 0; x < bgr.cols; ++x) {
        const float inv = 1.f / t[x];
        for (int c = 0; c < 3; ++c)
          o[3 * x + c] = cv::saturate_cast<uchar>((p[3 * x + c] - a[c]) * inv + a[c]);
      }
    }
  });
}

}  // namespace uwar::enhance
