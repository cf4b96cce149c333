#include "uwar/enhance/auto.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "uwar/enhance/filters.hpp"
#include "uwar/enhance/white_balance.hpp"
#include "uwar/error.hpp"
#include "uwar/marker.hpp"

namespace uwar::enhance {

namespace {

const char *const kNames[kAutoArmCount] = {"none",    "clahe2",  "clahe4",    "deblur1", "deblur4",
                                           "stretch", "mbstretch", "wb",     "mbwb"};

// Histogram of y inside roi (where mask, when given, is nonzero).
uint32_t histogram(const cv::Mat &y, cv::Rect roi, const cv::Mat &mask, std::array<uint32_t, 256> &h) {
  h.fill(0);
  uint32_t n = 0;
  for (int r = roi.y; r < roi.y + roi.height; r++) {
    const uint8_t *p = y.ptr<uint8_t>(r) + roi.x;
    if (mask.empty()) {
      // Four sub-histograms would be faster; one pass is well under a millisecond per megapixel.
      for (int c = 0; c < roi.width; c++) h[p[c]]++;
      n += (uint32_t) roi.width;
    } else {
      const uint8_t *m = mask.ptr<uint8_t>(r) + roi.x;
      for (int c = 0; c < roi.width; c++)
        if (m[c]) {
          h[p[c]]++;
          n++;
        }
    }
  }
  return n;
}

// low: the smallest v with count(<= v) > black% of n; high: the smallest v with count(<= v) >=
// white% of n (the definition of percentile_stretch in white_balance.hpp).
void percentiles(const std::array<uint32_t, 256> &h, uint32_t n, double black, double white, int &low,
                 int &high) {
  const double lo_count = black / 100.0 * n, hi_count = white / 100.0 * n;
  uint64_t cum = 0;
  low = -1;
  high = 255;
  for (int v = 0; v < 256; v++) {
    cum += h[v];
    if (low < 0 && (black <= 0 ? cum > 0 : (double) cum > lo_count)) low = v;
    if ((double) cum >= hi_count) {
      high = v;
      break;
    }
  }
  if (low < 0) low = 0;
}

// Fills lut with the linear map low -> 0, high -> 255 (identity when high <= low).
void stretch_table(int low, int high, std::array<uint8_t, 256> &lut) {
  for (int v = 0; v < 256; v++) {
    if (high <= low) {
      lut[v] = (uint8_t) v;
    } else {
      const int o = (int) std::lround((v - low) * 255.0 / (high - low));
      lut[v] = (uint8_t) std::clamp(o, 0, 255);
    }
  }
}

void apply_table(cv::Mat &y, cv::Rect roi, const std::array<uint8_t, 256> &lut) {
  for (int r = roi.y; r < roi.y + roi.height; r++) {
    uint8_t *p = y.ptr<uint8_t>(r) + roi.x;
    for (int c = 0; c < roi.width; c++) p[c] = lut[p[c]];
  }
}

// One quad's bounding box (q: 8 floats, x and y of its corners, in a from-frame scaled by
// sx, sy), grown by `grow` of its larger side on every side and clipped to `size`; empty when
// a corner is not finite.
cv::Rect grown_quad_box(const float *q, double sx, double sy, double grow, cv::Size size) {
  float x0 = q[0], x1 = x0, y0 = q[1], y1 = y0;
  for (int k = 1; k < 4; k++) {
    x0 = std::min(x0, q[2 * k]);
    x1 = std::max(x1, q[2 * k]);
    y0 = std::min(y0, q[2 * k + 1]);
    y1 = std::max(y1, q[2 * k + 1]);
  }
  if (!std::isfinite(x0) || !std::isfinite(x1) || !std::isfinite(y0) || !std::isfinite(y1)) return {};
  const double g = grow * std::max((x1 - x0) * sx, (y1 - y0) * sy);
  return cv::Rect(cv::Point((int) std::floor(x0 * sx - g), (int) std::floor(y0 * sy - g)),
                  cv::Point((int) std::ceil(x1 * sx + g) + 1, (int) std::ceil(y1 * sy + g) + 1)) &
         cv::Rect(cv::Point(0, 0), size);
}

}  // namespace

const char *auto_arm_name(int arm) { return arm >= 0 && arm < kAutoArmCount ? kNames[arm] : "?"; }

int auto_arm_from_name(const std::string &name) {
  for (int a = 0; a < kAutoArmCount; a++)
    if (name == kNames[a]) return a;
  return -1;
}

void AutoEnhancer::apply(cv::Mat &y, int arm, const std::vector<float> &marker_quads, int from_w,
                         int from_h) {
  if (y.type() != CV_8UC1) throw Error("uwauto: the plane must be 8-bit single-channel");
  const cv::Rect all(0, 0, y.cols, y.rows);
  switch (arm) {
    case kAutoNone: return;
    case kAutoClahe2: clahe_.apply(y, 2.0, 8, 8); return;
    case kAutoClahe4: clahe_.apply(y, 4.0, 8, 8); return;
    case kAutoDeblur1: unsharp(y, 2.8, 1.0, blur_, blurred_); return;
    case kAutoDeblur4: unsharp(y, 2.8, 4.0, blur_, blurred_); return;
    case kAutoStretch:
    case kAutoMarkerStretch: {
      uint32_t n = 0;
      if (arm == kAutoMarkerStretch && !marker_quads.empty() && from_w > 0 && from_h > 0) {
        const cv::Rect box = marker_region_mask(marker_quads, from_w, from_h, 0.1, y.size(), mask_);
        if (!box.empty()) n = histogram(y, box, mask_, hist_);
      }
      if (n == 0) n = histogram(y, all, cv::Mat(), hist_);
      if (n == 0) return;
      int low, high;
      percentiles(hist_, n, arm == kAutoStretch ? 2.0 : 3.0, arm == kAutoStretch ? 98.0 : 97.0, low, high);
      stretch_table(low, high, lut_);
      apply_table(y, all, lut_);
      return;
    }
    case kAutoWb:
    case kAutoMbwb: throw Error(std::string("uwauto: ") + auto_arm_name(arm) + " is a colour enhancement (apply_color)");
    default: throw Error("uwauto: unknown enhancement " + std::to_string(arm));
  }
}

void AutoEnhancer::apply_color(cv::Mat &packed, const imgproc::PackedLayout &layout, int arm,
                               const std::vector<float> &marker_quads, int from_w, int from_h) {
  if (packed.depth() != CV_8U || (packed.channels() != 3 && packed.channels() != 4))
    throw Error("uwauto: a colour arm needs a packed 8-bit RGB image");
  if (arm == kAutoWb) {
    white_balance(packed, layout, kAutoWbBlack, kAutoWbWhite, rgb_hist_, rgb_lut_);
    return;
  }
  if (arm != kAutoMbwb) throw Error(std::string("uwauto: ") + auto_arm_name(arm) + " is not a colour enhancement");
  RgbStretch s;
  if (!marker_stretch(packed, layout, marker_quads, from_w, from_h, kAutoMbwbMargin, kAutoWbBlack, kAutoWbWhite,
                      rgb_hist_, rgb_mask_, &s)) {
    rgb_histograms(packed, layout, rgb_hist_);
    s = percentile_stretch(rgb_hist_, kAutoWbBlack, kAutoWbWhite);
  }
  stretch_lut(s, layout, rgb_lut_);
  apply_lut(packed, rgb_lut_);
}

int AutoEnhancer::apply_protected(cv::Mat &y, int arm, int keep, const std::vector<float> &marker_quads,
                                  int from_w, int from_h, double grow) {
  boxes_.clear();
  if (arm != keep && from_w > 0 && from_h > 0) {
    const double sx = (double) y.cols / from_w, sy = (double) y.rows / from_h;
    for (size_t q = 0; q + 8 <= marker_quads.size(); q += 8) {
      const cv::Rect box = grown_quad_box(&marker_quads[q], sx, sy, grow, y.size());
      if (!box.empty()) boxes_.push_back(box);
    }
  }
  if (boxes_.empty()) {
    apply(y, arm, marker_quads, from_w, from_h);
    return 0;
  }
  kept_.create(y.size(), CV_8UC1);  // allocated once per frame size
  if (keep == kAutoNone) {
    for (const cv::Rect &b : boxes_) y(b).copyTo(kept_(b));
  } else {
    y.copyTo(kept_);
    apply(kept_, keep, marker_quads, from_w, from_h);
  }
  apply(y, arm, marker_quads, from_w, from_h);
  for (const cv::Rect &b : boxes_) kept_(b).copyTo(y(b));
  return (int) boxes_.size();
}

int stretch_regions(cv::Mat &y, const std::vector<float> &quads, int from_w, int from_h, double margin,
                    double black, double white, int max_regions, double max_area_fraction) {
  if (y.type() != CV_8UC1 || from_w <= 0 || from_h <= 0 || quads.size() < 8) return 0;
  const double sx = (double) y.cols / from_w, sy = (double) y.rows / from_h;
  const double budget = max_area_fraction * y.cols * y.rows;
  double used = 0;
  int done = 0;
  std::array<uint32_t, 256> h;
  std::array<uint8_t, 256> lut;
  for (size_t q = 0; q + 8 <= quads.size() && done < max_regions; q += 8) {
    const cv::Rect roi = grown_quad_box(&quads[q], sx, sy, margin, y.size());
    if (roi.width < 4 || roi.height < 4) continue;
    if (used + roi.area() > budget) continue;
    used += roi.area();
    const uint32_t n = histogram(y, roi, cv::Mat(), h);
    int low, high;
    percentiles(h, n, black, white, low, high);
    if (high - low < 2 || (low == 0 && high == 255)) continue;
    stretch_table(low, high, lut);
    apply_table(y, roi, lut);
    done++;
  }
  return done;
}

double MarkerTrust::score(uint64_t frame, const int *ids, int n) {
  double s = 0;
  for (int i = 0; i < n; i++) {
    uint64_t &last = last_[(unsigned) ids[i] % last_.size()];
    const bool known = last != kNever && last < frame && frame - last <= (uint64_t) window_;
    s += known ? 1.0 : fresh_;
    if (last == kNever || frame > last) last = frame;
  }
  return s;
}

void AutoChooser::reset() {
  for (Slot &s : ring_) s = Slot();
  num_.fill(0);
  den_.fill(0);
  sq_.fill(0);
  last_probe_.fill(0);
  empty_.fill(0);
  alarm_ = false;
  incumbent_ = (cfg_.arms >> cfg_.initial) & 1u ? cfg_.initial : kAutoNone;
  if (!((cfg_.arms >> incumbent_) & 1u))
    for (int a = 0; a < kAutoArmCount; a++)
      if ((cfg_.arms >> a) & 1u) {
        incumbent_ = a;
        break;
      }
  credit_ = 0;
  block_arm_ = -1;
  block_left_ = settle_left_ = 0;
  base_mean_ = fast_mean_ = long_mean_ = 0;
  incumbent_frames_ = 0;
  last_probe_frame_ = 0;
  switches_ = 0;
  any_probe_ = false;
}

int AutoChooser::next_probe_arm(uint64_t frame, double *priority) const {
  int best = -1;
  double best_p = -1e300;
  const double scale = std::max(1.0, base_mean_);
  for (int a = 0; a < kAutoArmCount; a++) {
    if (a == incumbent_ || !((cfg_.arms >> a) & 1u)) continue;
    double p;
    if (den_[a] < 0.3) {
      // Never probed (or only while nothing was in view, which is not counted): optimistic,
      // half the incumbent's reward to gain (an arm that has shown a larger gain is confirmed
      // first); the least recently tried first, in arm order at the start, so that every arm
      // has been tried when the first markers come into view.
      p = 0.5 * scale + 1e-9 * (double) (frame - last_probe_[a]);
    } else {
      const double age = (double) (frame - last_probe_[a]);
      p = num_[a] / den_[a] + (cfg_.ucb > 0 ? cfg_.ucb * stderr_of(a) : scale * 0.15 / std::sqrt(den_[a])) +
          scale * age / cfg_.forget_frames;
    }
    // The incumbent found markers for long and finds none now (the water or the scene
    // changed): each probe of an arm that saw nothing too (not counted) since its last counted
    // one halves a cap on it, so that one arm, tried just at the change and keeping its older
    // gain, does not take every probe from the others, which may find what the incumbent lost
    // (it did for 150 frames). Not while markers are only coming into view (env2's approach).
    if (empty_[a] > 0 && long_mean_ > 0.5) p = std::min(p, std::ldexp(0.5 * scale, -empty_[a]));
    if (p > best_p) {
      best_p = p;
      best = a;
    }
  }
  if (priority) *priority = best_p;
  return best;
}

int AutoChooser::choose(uint64_t frame) {
  Slot &s = slot(frame);
  s = Slot();
  s.frame = frame;
  s.base = incumbent_;
  s.arm = incumbent_;
  if (block_left_ > 0) {  // inside a probe block
    s.arm = block_arm_;
    s.probe = true;
    last_probe_[block_arm_] = frame;
    last_probe_frame_ = frame;
    if (--block_left_ == 0) settle_left_ = cfg_.settle;
  } else if (settle_left_ > 0) {  // the detector settles back on the incumbent
    s.skip = true;
    settle_left_--;
  } else {
    // The incumbent's reward fell well below its usual (the water or the scene changed): probe
    // as in the warm-up until it recovers or another arm wins.
    const bool alarm = long_mean_ > 0.5 && fast_mean_ < 0.7 * long_mean_ - 0.25;
    // When the incumbent's reward collapses (below alarm_drop of its usual: more than the
    // camera's sway) what was learnt of the other arms is of the old water: it counts a
    // quarter (their standard errors double, so they are probed again soon). Before, an arm
    // that lost in clear water kept its loss, re-based on the new incumbent, and was not
    // probed for 400 frames after the water turned murky where it was the best.
    const bool collapse = alarm && fast_mean_ < cfg_.alarm_drop * long_mean_;
    if (collapse && !alarm_) {
      for (int a = 0; a < kAutoArmCount; a++) {
        num_[a] *= cfg_.alarm_keep;
        den_[a] *= cfg_.alarm_keep;
        sq_[a] *= cfg_.alarm_keep;
      }
    }
    alarm_ = collapse;
    // Probing is free while the incumbent finds nothing (no marker to lose): probe as much as
    // in an alarm. In env2's approach the markers appear far away first, where only CLAHE
    // finds them; a frame-count warm-up had passed before there was anything to learn.
    const bool nothing = incumbent_frames_ >= 2 && fast_mean_ < 0.1;
    if (cfg_.probe_share > 0) {  // 0: never probe, never change
      double share = alarm || nothing ? cfg_.warmup_share
                                      : (int64_t) frame < cfg_.warmup ? std::max(cfg_.probe_share, cfg_.early_share) : cfg_.probe_share;
      if (promising()) share = std::max(share, cfg_.promising_share);
      credit_ += share;
    }
    const int len = std::max(1, cfg_.probe_frames);
    if (credit_ >= len && (!any_probe_ || frame >= last_probe_frame_ + 2)) {
      double priority = 0;
      const int a = next_probe_arm(frame, &priority);
      // Every arm is known to lose, even optimistically: no probe until the bonus for the
      // frames since its last one lifts an arm above the incumbent (a probe of a hopeless arm
      // costs markers; the water may have changed after forget_frames x its loss / reward).
      if (a >= 0 && priority < 0 && !alarm) {
        credit_ = len;
      } else if (a >= 0) {
        credit_ -= len;
        s.arm = a;
        s.probe = true;
        s.skip = cfg_.settle > 0;  // the detector's frame-to-frame state still fits the incumbent
        last_probe_[a] = frame;
        last_probe_frame_ = frame;
        any_probe_ = true;
        block_arm_ = a;
        block_left_ = len - 1;
        if (block_left_ == 0) settle_left_ = cfg_.settle;
      } else {
        credit_ = 0;
      }
    }
  }
  // Probes whose neighbours will never report (dropped frames) are settled with what there is.
  evaluate(frame > 0 ? frame - 1 : 0);
  return s.arm;
}

void AutoChooser::feedback(uint64_t frame, double reward) {
  Slot &s = slot(frame);
  if (s.frame != frame || s.has_reward) return;
  s.reward = reward;
  s.has_reward = true;
  if (!s.probe && !s.skip && s.arm == incumbent_) {
    incumbent_frames_++;
    base_mean_ = base_mean_ == 0 ? reward : 0.9 * base_mean_ + 0.1 * reward;
    fast_mean_ = 0.6 * fast_mean_ + 0.4 * reward;
    long_mean_ = long_mean_ == 0 ? reward : 0.99 * long_mean_ + 0.01 * reward;
  }
  evaluate(frame);
}

void AutoChooser::evaluate(uint64_t latest) {
  for (Slot &p : ring_) {
    if (p.frame == ~uint64_t(0) || !p.probe || p.evaluated) continue;
    if (p.skip) {
      p.evaluated = true;
      continue;
    }
    const bool final = latest >= p.frame + (uint64_t) cfg_.neighbour_span;
    if (!p.has_reward) {
      if (latest >= p.frame + kRing / 2) p.evaluated = true;  // never reported
      continue;
    }
    evaluate_probe(p, final);
  }
}

bool AutoChooser::evaluate_probe(Slot &p, bool final) {
  auto neighbour = [&](int dir, double &r) {
    for (int d = 1; d <= cfg_.neighbour_span; d++) {
      if (dir < 0 && p.frame < (uint64_t) d) return false;
      const uint64_t f = dir < 0 ? p.frame - d : p.frame + d;
      const Slot &n = ring_[f % kRing];
      if (n.frame != f) continue;
      if (n.probe || n.skip || n.arm != p.base) continue;
      if (!n.has_reward) {
        if (dir > 0) return false;  // not reported yet
        continue;
      }
      r = n.reward;
      return true;
    }
    return false;
  };
  double before = 0, after = 0;
  const bool hb = neighbour(-1, before), ha = neighbour(+1, after);
  if (!(hb && ha) && !final) return false;
  p.evaluated = true;
  if (!hb && !ha) return false;
  if (p.base != incumbent_) return false;  // compared with an arm that is no longer the reference
  const double ref = hb && ha ? 0.5 * (before + after) : (hb ? before : after);
  if (cfg_.skip_empty && p.reward <= 0 && before <= 0 && after <= 0) {  // nothing in view
    empty_[p.arm] = std::min(empty_[p.arm] + 1, 16);
    return false;
  }
  empty_[p.arm] = 0;
  const double adv = p.reward - ref;
  // The compared frames of one block count as one probe together (they share the scene).
  const int compared = std::max(1, cfg_.probe_frames - (cfg_.settle > 0 ? 1 : 0));
  const double w = 1.0 / compared, d = std::pow(cfg_.decay, w);
  if (den_[p.arm] >= 1.0) {
    // The water changed (this difference is far outside the arm's spread so far): forget.
    const double m = num_[p.arm] / den_[p.arm];
    const double sd = std::sqrt(std::max(sq_[p.arm] / den_[p.arm] - m * m, 0.25));
    if (std::abs(adv - m) > 3.0 * sd + 0.5) num_[p.arm] = den_[p.arm] = sq_[p.arm] = 0;
  }
  num_[p.arm] = d * num_[p.arm] + w * adv;
  sq_[p.arm] = d * sq_[p.arm] + w * adv * adv;
  den_[p.arm] = d * den_[p.arm] + w;
  maybe_switch();
  return true;
}

double AutoChooser::stderr_of(int a) const {
  if (den_[a] <= 0) return 1e9;
  const double m = num_[a] / den_[a];
  // Rewards are marker counts: at least a quarter marker squared of spread per probe, less when
  // the incumbent finds less than a marker a frame (a count's spread shrinks with it).
  const double var = std::max(sq_[a] / den_[a] - m * m, 0.25 * sparse_scale());
  return std::sqrt(var / den_[a]);
}

bool AutoChooser::promising() const {
  if (cfg_.promising_share <= 0) return false;
  for (int a = 0; a < kAutoArmCount; a++) {
    if (a == incumbent_ || !((cfg_.arms >> a) & 1u) || den_[a] < 0.3) continue;
    const double m = num_[a] / den_[a];
    if (m > 0 && m - cfg_.promising_se * stderr_of(a) > 0) return true;
  }
  return false;
}

void AutoChooser::maybe_switch() {
  int best = -1;
  double best_mean = 0;
  const double margin = std::max(cfg_.margin * sparse_scale(), cfg_.margin_rel * base_mean_);
  for (int a = 0; a < kAutoArmCount; a++) {
    if (a == incumbent_ || den_[a] < cfg_.min_weight) continue;
    const double m = num_[a] / den_[a];
    // A sustained gain: above the margin, and by more than the noise of the paired differences.
    if (m > margin && m - cfg_.confidence * stderr_of(a) > 0 && m > best_mean) {
      best_mean = m;
      best = a;
    }
  }
  if (best < 0) return;
  const double s = best_mean, w = den_[best], sq = sq_[best];
  for (int a = 0; a < kAutoArmCount; a++) {
    if (a == best || a == incumbent_ || den_[a] <= 0) continue;
    // Re-based on the new incumbent: x -> x - s.
    sq_[a] = sq_[a] - 2 * s * num_[a] + s * s * den_[a];
    num_[a] = num_[a] - s * den_[a];
  }
  num_[incumbent_] = -s * w;
  sq_[incumbent_] = sq;
  den_[incumbent_] = w;
  num_[best] = den_[best] = sq_[best] = 0;
  incumbent_ = best;
  base_mean_ += s;
  fast_mean_ = long_mean_ = base_mean_;
  switches_++;
}

}  // namespace uwar::enhance
