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
    if (decoder_.decode_id(gray, q, id, true, out)) return true;
  }
  if (!params_.sample_predicted) return false;
  if (!decoder_.decode_id(gray, predicted, id, true, out)) return false;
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
