#include "uwar/imgproc/polygon.hpp"

#include <cmath>

namespace uwar::imgproc {

void approx_closed_polygon(const cv::Point *c, int n, double eps, std::vector<cv::Point> &out,
                           std::vector<std::pair<int, int>> &stack) {
  out.clear();
  stack.clear();
  if (n == 0) return;
  const double eps2 = eps * eps;
  auto next = [n](int i) { return i + 1 == n ? 0 : i + 1; };

  // 1. Two nearly farthest points: from point 0 to its farthest, from there to its
  //    farthest, three times. far keeps its value when every point equals the start.
  int start = 0, far = 0;
  bool within = false;
  for (int iter = 0; iter < 3; ++iter) {
    start = (start + far) % n;
    double max_d = 0;
    for (int j = 1, p = next(start); j < n; ++j, p = next(p)) {
      const double dx = c[p].x - c[start].x, dy = c[p].y - c[start].y;
      const double d = dx * dx + dy * dy;
      if (d > max_d) max_d = d, far = j;
    }
    within = max_d <= eps2;
  }
  if (within) {
    out.push_back(c[start]);
  } else {
    const int split = (start + far) % n;
    stack.emplace_back(split, start);  // the second half, done after
    stack.emplace_back(start, split);
  }

  // 2. Split each run [s, e] at its point farthest from the chord while that is beyond eps;
  //    a run within eps contributes its start point.
  while (!stack.empty()) {
    const auto [s, e] = stack.back();
    stack.pop_back();
    bool keep_start = true;
    int split = s;
    if (next(s) != e) {
      const double dx = c[e].x - c[s].x, dy = c[e].y - c[s].y;
      double max_d = 0;
      for (int p = next(s); p != e; p = next(p)) {
        // Distance to the chord times its length; with coincident ends (a contour that
        // comes back to a pixel; OpenCV asserts there) the distance to the point.
        const double d = dx || dy ? std::fabs((c[p].y - c[s].y) * dx - (c[p].x - c[s].x) * dy)
                                  : std::hypot(c[p].x - c[s].x, c[p].y - c[s].y);
        if (d > max_d) max_d = d, split = p;
      }
      // (max_d == 0: a straight run; kept whatever eps is, so a NaN eps cannot split forever)
      keep_start = max_d == 0 || max_d * max_d <= eps2 * (dx || dy ? dx * dx + dy * dy : 1.0);
    }
    if (keep_start) {
      out.push_back(c[s]);
    } else {
      stack.emplace_back(split, e);
      stack.emplace_back(s, split);
    }
  }

  // 3. Drop points that lie within eps/sqrt(2) of the line through their neighbours, between
  //    them, on slanted runs; in place, cyclically, as OpenCV does.
  const int count = static_cast<int>(out.size());
  int kept = count;
  int pos = 0, wpos = 0;
  cv::Point from = out[count - 1], pt = out[0];
  pos = count > 1 ? 1 : 0;
  for (int i = 0; i < count && kept > 2; ++i) {
    const cv::Point to = out[pos];
    pos = pos + 1 == count ? 0 : pos + 1;
    const double dx = to.x - from.x, dy = to.y - from.y;
    const double d = std::fabs((pt.x - from.x) * dy - (pt.y - from.y) * dx);
    const double along = (double) (pt.x - from.x) * (to.x - pt.x) + (double) (pt.y - from.y) * (to.y - pt.y);
    if (d * d <= 0.5 * eps2 * (dx * dx + dy * dy) && dx != 0 && dy != 0 && along >= 0) {
      --kept;
      out[wpos] = from = to;
      wpos = wpos + 1 == count ? 0 : wpos + 1;
      pt = out[pos];
      pos = pos + 1 == count ? 0 : pos + 1;
      ++i;
      continue;
    }
    out[wpos] = from = pt;
    wpos = wpos + 1 == count ? 0 : wpos + 1;
    pt = to;
  }
  out.resize(kept);
}

}  // namespace uwar::imgproc
