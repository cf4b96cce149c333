#include "uwar/score/match.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace uwar::score {

std::string_view canonical_family(std::string_view family) {
  constexpr std::string_view opencv_prefix = "DICT_APRILTAG_";
  if (family.size() > opencv_prefix.size() && family.substr(0, opencv_prefix.size()) == opencv_prefix) {
    const std::string_view rest = family.substr(opencv_prefix.size());
    for (std::string_view native : {"tag16h5", "tag25h9", "tag36h11"})
      if (rest == native.substr(3)) return native;
  }
  return family;
}

int corner_shift(std::string_view detection_family, std::string_view truth_family) {
  if (detection_family == truth_family) return 0;
  if (canonical_family(detection_family) != canonical_family(truth_family)) return -1;
  return 2;  // one is OpenCV's name, the other libapriltag's: half a turn apart
}

double mean_corner_distance(const Quad &a, const Quad &b, int shift) {
  double sum = 0;
  for (int k = 0; k < 4; ++k) {
    const int j = (k + shift) % 4;
    sum += std::hypot(a.corners[2 * j] - b.corners[2 * k], a.corners[2 * j + 1] - b.corners[2 * k + 1]);
  }
  return sum / 4;
}

double quad_size_px(const Quad &q) {
  double area2 = 0;
  for (int k = 0; k < 4; ++k) {
    const int n = (k + 1) % 4;
    area2 += (double) q.corners[2 * k] * q.corners[2 * n + 1] - (double) q.corners[2 * n] * q.corners[2 * k + 1];
  }
  return std::sqrt(std::fabs(area2) / 2);
}

void match_frame(const std::vector<Quad> &truth, const std::vector<Quad> &detections,
                 double max_mean_distance, FrameMatch &out) {
  if (!(max_mean_distance >= 0))
    throw std::invalid_argument("match distance must be >= 0, got " + std::to_string(max_mean_distance));
  out.truth_to_detection.assign(truth.size(), -1);
  out.detection_to_truth.assign(detections.size(), -1);
  out.truth_error.assign(truth.size(), -1.0);
  out.tp = out.fp = out.misses = 0;
  out.squared_corner_error = 0;
  out.n_corners = 0;

  // Closest pair first, repeatedly: a frame holds a few dozen markers at most, so the
  // quadratic scan is cheaper than building and sorting a candidate list.
  for (;;) {
    double best = std::numeric_limits<double>::infinity();
    int bt = -1, bd = -1, bs = 0;
    for (size_t t = 0; t < truth.size(); ++t) {
      if (out.truth_to_detection[t] >= 0) continue;
      for (size_t d = 0; d < detections.size(); ++d) {
        if (out.detection_to_truth[d] >= 0) continue;
        if (detections[d].id != truth[t].id) continue;
        const int shift = corner_shift(detections[d].family, truth[t].family);
        if (shift < 0) continue;
        const double e = mean_corner_distance(truth[t], detections[d], shift);
        if (e <= max_mean_distance && e < best) best = e, bt = (int) t, bd = (int) d, bs = shift;
      }
    }
    if (bt < 0) break;
    out.truth_to_detection[bt] = bd;
    out.detection_to_truth[bd] = bt;
    out.truth_error[bt] = best;
    ++out.tp;
    for (int k = 0; k < 4; ++k) {
      const int j = (k + bs) % 4;
      const double dx = truth[bt].corners[2 * j] - detections[bd].corners[2 * k];
      const double dy = truth[bt].corners[2 * j + 1] - detections[bd].corners[2 * k + 1];
      out.squared_corner_error += dx * dx + dy * dy;
    }
    out.n_corners += 4;
  }
  out.misses = truth.size() - out.tp;
  out.fp = detections.size() - out.tp;
}

void ScoreTotals::add(const FrameMatch &m) {
  ++frames;
  tp += m.tp;
  fp += m.fp;
  misses += m.misses;
  squared_corner_error += m.squared_corner_error;
  n_corners += m.n_corners;
}

double ScoreTotals::recall() const { return tp + misses ? (double) tp / (tp + misses) : 0.0; }
double ScoreTotals::precision() const { return tp + fp ? (double) tp / (tp + fp) : 0.0; }
double ScoreTotals::corner_rmse() const {
  return n_corners ? std::sqrt(squared_corner_error / n_corners) : 0.0;
}

}  // namespace uwar::score
