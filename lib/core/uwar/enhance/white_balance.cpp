#include "uwar/enhance/white_balance.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace uwar::enhance {

void rgb_histograms(const cv::Mat &packed, const imgproc::PackedLayout &layout, RgbHistograms &out,
                    const cv::Mat &mask, cv::Rect roi) {
  CV_Assert(packed.depth() == CV_8U && packed.channels() == layout.pixel_stride);
  CV_Assert(mask.empty() || (mask.type() == CV_8UC1 && mask.size() == packed.size()));
  for (auto &b : out.bins) b.fill(0);
  out.count = 0;
  if (roi.empty()) roi = cv::Rect(0, 0, packed.cols, packed.rows);
  roi &= cv::Rect(0, 0, packed.cols, packed.rows);
  const int ps = layout.pixel_stride, r = layout.r, g = layout.g, b = layout.b;
  uint32_t *hr = out.bins[0].data(), *hg = out.bins[1].data(), *hb = out.bins[2].data();
  uint64_t n = 0;
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    const uint8_t *p = packed.ptr<uint8_t>(y) + roi.x * ps;
    if (mask.empty()) {
      for (int x = 0; x < roi.width; ++x, p += ps) {
        ++hr[p[r]];
        ++hg[p[g]];
        ++hb[p[b]];
      }
      n += roi.width;
    } else {
      const uint8_t *m = mask.ptr<uint8_t>(y) + roi.x;
      for (int x = 0; x < roi.width; ++x, p += ps) {
        if (!m[x]) continue;
        ++hr[p[r]];
        ++hg[p[g]];
        ++hb[p[b]];
        ++n;
      }
    }
  }
  out.count = n;
}

std::string percentile_problem(double black, double white) {
  if (black < white) return "";
  char msg[128];
  std::snprintf(msg, sizeof msg, "black-percentile (%g) must be below white-percentile (%g)", black, white);
  return msg;
}

RgbStretch percentile_stretch(const RgbHistograms &h, double black, double white) {
  CV_Assert(black >= 0 && black < white && white <= 100 && h.count > 0);
  RgbStretch s;
  const double n = static_cast<double>(h.count);
  const double lo_count = black / 100.0 * n, hi_count = white / 100.0 * n;
  for (int c = 0; c < 3; ++c) {
    uint64_t cum = 0;
    int lo = -1, hi = 255;
    for (int v = 0; v < 256; ++v) {
      cum += h.bins[c][v];
      if (lo < 0 && static_cast<double>(cum) > lo_count) lo = v;
      if (static_cast<double>(cum) >= hi_count) {
        hi = v;
        break;
      }
    }
    s.low[c] = lo < 0 ? hi : lo;
    s.high[c] = hi;
  }
  return s;
}

void stretch_lut(const RgbStretch &s, const imgproc::PackedLayout &layout, cv::Mat &lut) {
  const int ps = layout.pixel_stride;
  lut.create(1, 256, CV_8UC(ps));
  uint8_t *d = lut.ptr<uint8_t>(0);
  const int offsets[3] = {layout.r, layout.g, layout.b};
  for (int v = 0; v < 256; ++v)
    for (int k = 0; k < ps; ++k) d[v * ps + k] = static_cast<uint8_t>(v);  // alpha/padding
  for (int c = 0; c < 3; ++c) {
    const int lo = s.low[c], hi = s.high[c];
    if (hi <= lo) continue;  // flat channel: nothing to stretch
    for (int v = 0; v < 256; ++v) {
      const double o = std::round((v - lo) * 255.0 / (hi - lo));
      d[v * ps + offsets[c]] = static_cast<uint8_t>(std::clamp(o, 0.0, 255.0));
    }
  }
}

void apply_lut(cv::Mat &packed, const cv::Mat &lut) { cv::LUT(packed, lut, packed); }

RgbStretch white_balance(cv::Mat &packed, const imgproc::PackedLayout &layout, double black, double white,
                         RgbHistograms &hist_scratch, cv::Mat &lut_scratch) {
  rgb_histograms(packed, layout, hist_scratch);
  const RgbStretch s = percentile_stretch(hist_scratch, black, white);
  stretch_lut(s, layout, lut_scratch);
  apply_lut(packed, lut_scratch);
  return s;
}

cv::Rect marker_region_mask(const std::vector<float> &quads, int from_w, int from_h, double margin,
                            cv::Size size, cv::Mat &mask) {
  CV_Assert(quads.size() % 8 == 0 && from_w > 0 && from_h > 0);
  mask.create(size, CV_8UC1);
  mask.setTo(0);
  const double sx = static_cast<double>(size.width) / from_w,
               sy = static_cast<double>(size.height) / from_h;
  // Growing every side by margin x size is scaling about the centre by 1 + 2 margin.
  const double grow = 1.0 + 2.0 * margin;
  cv::Rect box;
  for (size_t q = 0; q + 8 <= quads.size(); q += 8) {
    double cx = 0, cy = 0;
    for (int k = 0; k < 4; ++k) {
      cx += quads[q + 2 * k] * sx / 4;
      cy += quads[q + 2 * k + 1] * sy / 4;
    }
    cv::Point pts[4];
    for (int k = 0; k < 4; ++k) {
      const double x = cx + (quads[q + 2 * k] * sx - cx) * grow;
      const double y = cy + (quads[q + 2 * k + 1] * sy - cy) * grow;
      pts[k] = cv::Point(static_cast<int>(std::lround(x)), static_cast<int>(std::lround(y)));
    }
    cv::fillConvexPoly(mask, pts, 4, cv::Scalar(255));
    const cv::Rect r = cv::boundingRect(std::vector<cv::Point>(pts, pts + 4)) &
                       cv::Rect(0, 0, size.width, size.height);
    if (!r.empty()) box = box.empty() ? r : (box | r);
  }
  return box;
}

bool marker_stretch(const cv::Mat &packed, const imgproc::PackedLayout &layout, const std::vector<float> &quads,
                    int from_w, int from_h, double margin, double black, double white, RgbHistograms &hist,
                    cv::Mat &mask, RgbStretch *out) {
  if (quads.empty() || from_w <= 0 || from_h <= 0) return false;
  const cv::Rect box = marker_region_mask(quads, from_w, from_h, margin, packed.size(), mask);
  if (box.empty()) return false;
  rgb_histograms(packed, layout, hist, mask, box);
  if (hist.count == 0) return false;
  *out = percentile_stretch(hist, black, white);
  return true;
}

}  // namespace uwar::enhance
