#include "uwar/detect/board_recovery.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "uwar/detect/marker_bits.hpp"
#include "uwar/error.hpp"

namespace uwar::detect {

namespace {

double mean_side(const Quad &q) {
  double s = 0;
  for (int k = 0; k < 4; ++k) s += cv::norm(q[k] - q[(k + 1) % 4]);
  return s / 4;
}

cv::Point2f centre(const Quad &q) { return (q[0] + q[1] + q[2] + q[3]) * 0.25f; }

bool finite_quad(const Quad &q) {
  for (const auto &p : q)
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return false;
  return true;
}

// Convex, clockwise in image coordinates (y down), with no degenerate side.
bool convex_clockwise(const Quad &q) {
  for (int k = 0; k < 4; ++k) {
    const cv::Point2f a = q[(k + 1) % 4] - q[k], b = q[(k + 2) % 4] - q[(k + 1) % 4];
    if (a.x * b.y - a.y * b.x <= 0) return false;
  }
  return true;
}

}  // namespace

std::optional<pose::Board> named_board(const std::string &name, const std::string &file) {
  if (name.empty() || name == "none") return std::nullopt;
  if (name == "baiae" || name == "sheet") return pose::preset_board(name);
  if (name == "file") {
    if (file.empty()) throw Error("board 'file' needs the board-file property");
    std::vector<pose::Board> boards = pose::load_board_file(file);
    if (boards.size() != 1)
      throw Error("board file '" + file + "' holds " + std::to_string(boards.size()) +
                  " boards: recovery and tracking take one");
    return boards[0];
  }
  throw Error("board '" + name + "' is not one of none, baiae, sheet, file");
}

BoardRecovery::BoardRecovery(pose::Board board, std::shared_ptr<const Codebook> book, const RecoveryParams &params)
    : board_(std::move(board)), params_(params), decoder_(std::move(book), params.decode) {
  if (!board_.planar) throw Error("board '" + board_.name + "' is not planar: recovery needs a planar board");
  bool any = false;
  for (const auto &m : board_.markers) any = any || (m.first >= 0 && m.first < decoder_.codebook()->size());
  if (!any)
    throw Error("board '" + board_.name + "' has no marker id in dictionary '" + decoder_.codebook()->name() + "'");
}

bool BoardRecovery::fit(const Markers &markers, cv::Matx33d &h, std::vector<int> *outliers) {
  if (outliers) outliers->clear();
  members_.clear();
  for (size_t i = 0; i < markers.size(); ++i)
    if (board_.markers.count(markers[i].id) && finite_quad(markers[i].corners)) members_.push_back((int) i);
  // One marker per id: a second one with the same id cannot be both.
  if ((int) members_.size() < std::max(1, params_.min_found)) return false;
  src_.clear();
  dst_.clear();
  double side = 0;
  for (int i : members_) {
    const auto &b = board_.markers.at(markers[i].id);
    for (int k = 0; k < 4; ++k) {
      src_.push_back(board_plane_point(b[k]));
      dst_.push_back(markers[i].corners[k]);
    }
    side += mean_side(markers[i].corners);
  }
  side /= members_.size();
  if (members_.size() == 1) {
    h = quad_homography(src_.data(), dst_.data());
    return std::isfinite(h(0, 0));
  }
  const double tol = params_.fit_tolerance * side;
  cv::Mat H = cv::findHomography(src_, dst_, cv::RANSAC, tol, inlier_mask_, 200, 0.995);
  if (H.empty()) return false;
  // Markers with a corner off the RANSAC fit are outliers; the rest refit by least squares.
  std::vector<cv::Point2f> in_src, in_dst;
  for (size_t j = 0; j < members_.size(); ++j) {
    bool fits = true;
    for (int k = 0; k < 4; ++k) fits = fits && inlier_mask_[4 * j + k];
    if (!fits) {
      if (outliers) outliers->push_back(members_[j]);
      continue;
    }
    for (int k = 0; k < 4; ++k) {
      in_src.push_back(src_[4 * j + k]);
      in_dst.push_back(dst_[4 * j + k]);
    }
  }
  if (in_src.size() < 4) return false;
  if (in_src.size() > 4) {
    cv::Mat H2 = cv::findHomography(in_src, in_dst, 0);
    if (!H2.empty()) H = H2;
  } else {
    h = quad_homography(in_src.data(), in_dst.data());
    return std::isfinite(h(0, 0));
  }
  h = cv::Matx33d(H.ptr<double>());
  return true;
}

bool BoardRecovery::predict(const cv::Matx33d &h, int id, Quad &quad) const {
  const auto it = board_.markers.find(id);
  if (it == board_.markers.end()) return false;
  for (int k = 0; k < 4; ++k) quad[k] = apply_homography(h, board_plane_point(it->second[k]));
  return finite_quad(quad) && convex_clockwise(quad);
}

bool refine_decoded_corners(const cv::Mat &gray, QuadDecoder &decoder, int id, double window_rate, Marker &m,
                            std::vector<cv::Point2f> &scratch) {
  const double cell = mean_side(m.corners) / decoder.codebook()->grid();
  const int win = std::max(2, (int) std::lround(window_rate * cell));
  scratch.assign(m.corners.begin(), m.corners.end());
  for (const auto &p : scratch)
    if (!(p.x >= win + 1 && p.y >= win + 1 && p.x < gray.cols - win - 1 && p.y < gray.rows - win - 1)) return false;
  cv::cornerSubPix(gray, scratch, cv::Size(win, win), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::MAX_ITER | cv::TermCriteria::EPS, 20, 0.05));
  Quad q;
  for (int k = 0; k < 4; ++k) {
    q[k] = scratch[k];
    if (!(cv::norm(q[k] - m.corners[k]) <= win)) return false;
  }
  Marker refined;
  if (!convex_clockwise(q) || !decoder.decode_id(gray, q, id, true, refined) || refined.hamming > m.hamming)
    return false;
  m = refined;
  return true;
}

namespace {

// Bilinear grey level at p; false outside the image.
inline bool sample(const cv::Mat &g, cv::Point2f p, float &v) {
  const float x = p.x, y = p.y;
  if (!(x >= 0 && y >= 0 && x < g.cols - 1 && y < g.rows - 1)) return false;
  const int x0 = (int) x, y0 = (int) y;
  const float fx = x - x0, fy = y - y0;
  const uchar *r0 = g.ptr<uchar>(y0) + x0, *r1 = g.ptr<uchar>(y0 + 1) + x0;
  v = (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
  return true;
}

struct Line {
  cv::Point2f p, d;  // a point and the unit direction
};

bool intersect(const Line &a, const Line &b, cv::Point2f &out) {
  const float den = a.d.x * b.d.y - a.d.y * b.d.x;
  if (std::abs(den) < 1e-6f) return false;
  const cv::Point2f w = b.p - a.p;
  const float t = (w.x * b.d.y - w.y * b.d.x) / den;
  out = a.p + t * a.d;
  return std::isfinite(out.x) && std::isfinite(out.y);
}

}  // namespace

bool fit_quad_edges(const cv::Mat &gray, const Quad &q, int grid, double search_cells, Quad &out,
                    double min_step, int samples) {
  CV_Assert(gray.type() == CV_8UC1);
  constexpr int kMaxSamples = 32;
  if (!finite_quad(q) || !convex_clockwise(q) || grid < 3 || samples < 5 || samples > kMaxSamples) return false;
  const double cell = mean_side(q) / grid;
  const float reach = (float) std::min(120.0, std::max(2.0, search_cells * cell));
  const float step = 0.5f;
  const int n_steps = (int) std::ceil(2 * reach / step) + 1;
  Line lines[4];
  // On the stack: no allocation per marker (cv::fitLine takes a Mat header over it).
  cv::Point2f pts[kMaxSamples];
  int n_pts = 0;
  float prof[512];
  if (n_steps + 4 > 512) return false;
  for (int k = 0; k < 4; ++k) {
    const cv::Point2f a = q[k], b = q[(k + 1) % 4];
    const float len = (float) cv::norm(b - a);
    const cv::Point2f d = (b - a) * (1.f / len);
    const cv::Point2f out_n(d.y, -d.x);  // clockwise quad (y down): the outside is on the left
    n_pts = 0;
    for (int i = 0; i < samples; ++i) {
      const float t = 0.15f + 0.7f * (i + 0.5f) / samples;
      const cv::Point2f base = a + t * (b - a);
      // Profile from inside (-reach - 1) to outside (+reach + 1), 3 samples across averaged.
      bool ok = true;
      for (int j = 0; j < n_steps + 4 && ok; ++j) {
        const float s = -reach - 1.f + j * step;
        float v0 = 0, v1 = 0, v2 = 0;
        const cv::Point2f c = base + s * out_n;
        ok = sample(gray, c - d, v0) && sample(gray, c, v1) && sample(gray, c + d, v2);
        prof[j] = (v0 + v1 + v2) / 3;
      }
      if (!ok) continue;
      // Step over 2 px (4 samples) centred at s; the strongest dark-to-bright one outward.
      int best = -1;
      float best_v = (float) min_step;
      for (int j = 2; j < n_steps + 2; ++j) {
        const float dv = prof[j + 2] - prof[j - 2];
        if (dv > best_v) best_v = dv, best = j;
      }
      if (best < 0) continue;
      float off = 0;
      if (best > 2 && best < n_steps + 1) {
        const float l = prof[best + 1] - prof[best - 3], r = prof[best + 3] - prof[best - 1];
        const float den = l - 2 * best_v + r;
        if (den < 0) off = std::clamp(0.5f * (l - r) / den, -0.5f, 0.5f);
      }
      const float s = -reach - 1.f + (best + off) * step;
      pts[n_pts++] = base + s * out_n;
    }
    if (n_pts * 8 < samples * 5) return false;
    cv::Vec4f lf;
    cv::fitLine(cv::Mat(n_pts, 1, CV_32FC2, pts), lf, cv::DIST_HUBER, 0, 0.01, 0.01);
    Line ln{{lf[2], lf[3]}, {lf[0], lf[1]}};
    // Off-line steps (a bit's edge, a speck) out, then the line again.
    double sq = 0;
    int kept = 0;
    const double tol = 1.0 + 0.1 * cell;
    for (int i = 0; i < n_pts; ++i) {
      const cv::Point2f w = pts[i] - ln.p;
      const float dist = std::abs(w.x * ln.d.y - w.y * ln.d.x);
      if (dist <= 2 * tol) pts[kept++] = pts[i], sq += dist * dist;
    }
    if (kept * 8 < samples * 5 || std::sqrt(sq / kept) > tol) return false;
    cv::fitLine(cv::Mat(kept, 1, CV_32FC2, pts), lf, cv::DIST_L2, 0, 0.01, 0.01);
    lines[k] = Line{{lf[2], lf[3]}, {lf[0], lf[1]}};
  }
  Quad r;
  for (int k = 0; k < 4; ++k) {
    if (!intersect(lines[(k + 3) % 4], lines[k], r[k])) return false;
    if (cv::norm(r[k] - q[k]) > reach + 1.0) return false;
  }
  if (!convex_clockwise(r)) return false;
  out = r;
  return true;
}

bool snap_to_edges(const cv::Mat &gray, QuadDecoder &decoder, int id, double search_cells, Marker &m) {
  const int grid = decoder.codebook()->grid();
  Quad fitted;
  Marker on;
  if (!fit_quad_edges(gray, m.corners, grid, search_cells, fitted) ||
      !fit_quad_edges(gray, fitted, grid, 0.3, fitted) || !decoder.decode_id(gray, fitted, id, true, on) ||
      on.hamming > m.hamming)
    return false;
  on.flags = m.flags;
  m = on;
  return true;
}

bool BoardRecovery::on_edges(const cv::Mat &gray, int id, Marker &m) {
  return snap_to_edges(gray, decoder_, id, params_.edge_search_cells, m);
}

bool BoardRecovery::decode_at(const cv::Mat &gray, int id, const Quad &predicted,
                              const std::vector<Quad> &rejected, Marker &out) {
  const double side = mean_side(predicted);
  const double tol = params_.match_tolerance * side;
  const cv::Point2f c = centre(predicted);
  // A rejected quad at the predicted place, in the predicted corner order.
  for (const Quad &r : rejected) {
    if (cv::norm(centre(r) - c) > tol) continue;
    int best_rot = -1;
    double best_err = tol;
    for (int rot = 0; rot < 4; ++rot) {
      double err = 0;
      for (int k = 0; k < 4; ++k) err = std::max(err, (double) cv::norm(r[(k + rot) % 4] - predicted[k]));
      if (err < best_err) best_err = err, best_rot = rot;
    }
    if (best_rot < 0) continue;
    Quad q;
    for (int k = 0; k < 4; ++k) q[k] = r[(k + best_rot) % 4];
    if (!decoder_.decode_id(gray, q, id, true, out)) continue;
    // A rejected quad's corner may be a glove's or a fish's (env3: 20-40 px off on one
    // corner): reported on the marker's edges only.
    if (!params_.fit_edges || on_edges(gray, id, out)) return true;
  }
  if (!params_.sample_predicted) return false;
  if (!decoder_.decode_id(gray, predicted, id, true, out)) return false;
  // The prediction of a homography of a few small markers is off by up to a cell: the id
  // decodes there, its corners do not belong to it. Only a quad on the marker's own edges,
  // decoding as well, is reported.
  if (params_.fit_edges && !on_edges(gray, id, out)) return false;
  if (params_.refine_corners) refine_decoded_corners(gray, decoder_, id, params_.refine_window_rate, out, refine_);
  return true;
}

int BoardRecovery::recover(const cv::Mat &gray, Markers &markers, const std::vector<Quad> &rejected) {
  cv::Matx33d h;
  if (!fit(markers, h)) return 0;
  const int grid = decoder_.codebook()->grid();
  int added = 0;
  const size_t found = markers.size();
  for (const auto &bm : board_.markers) {
    const int id = bm.first;
    bool present = false;
    for (size_t i = 0; i < found; ++i) present = present || markers[i].id == id;
    if (present || id < 0 || id >= decoder_.codebook()->size()) continue;
    Quad q;
    if (!predict(h, id, q)) continue;
    if (mean_side(q) < params_.min_cell_px * grid) continue;
    // Wholly inside the frame (the decoder also refuses quads mostly outside it).
    bool inside = true;
    for (const auto &p : q) inside = inside && p.x >= 0 && p.y >= 0 && p.x <= gray.cols - 1 && p.y <= gray.rows - 1;
    if (!inside) continue;
    Marker m;
    if (!decode_at(gray, id, q, rejected, m)) continue;
    m.flags |= kMarkerRecovered;
    markers.push_back(m);
    ++added;
  }
  return added;
}

}  // namespace uwar::detect
