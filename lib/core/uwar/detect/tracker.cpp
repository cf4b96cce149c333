#include "uwar/detect/tracker.hpp"
#include "uwar/detect/uwaruco_detector.hpp"
#include "uwar/error.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

namespace uwar::detect {

namespace {

double mean_side(const Quad &q) {
  double s = 0;
  for (int k = 0; k < 4; ++k) s += cv::norm(q[k] - q[(k + 1) % 4]);
  return s / 4;
}

double area(const Quad &q) {
  double a = 0;
  for (int k = 0; k < 4; ++k) a += q[k].x * q[(k + 1) % 4].y - q[(k + 1) % 4].x * q[k].y;
  return 0.5 * a;  // positive: clockwise in image coordinates
}

cv::Point2f centre(const Quad &q) { return (q[0] + q[1] + q[2] + q[3]) * 0.25f; }

bool convex_clockwise(const Quad &q) {
  for (int k = 0; k < 4; ++k) {
    const cv::Point2f a = q[(k + 1) % 4] - q[k], b = q[(k + 2) % 4] - q[(k + 1) % 4];
    if (a.x * b.y - a.y * b.x <= 0) return false;
  }
  return true;
}

bool inside(const Quad &q, const cv::Mat &g, float margin) {
  for (const auto &p : q)
    if (!(p.x >= margin && p.y >= margin && p.x <= g.cols - 1 - margin && p.y <= g.rows - 1 - margin)) return false;
  return true;
}

double max_corner_distance(const Quad &a, const Quad &b) {
  double e = 0;
  for (int k = 0; k < 4; ++k) e = std::max(e, (double) cv::norm(a[k] - b[k]));
  return e;
}

}  // namespace

MarkerTracker::MarkerTracker(const TrackerParams &params, std::shared_ptr<const Codebook> book,
                             std::optional<pose::Board> board)
    : params_(params), book_(std::move(book)) {
  if (book_) decoder_ = std::make_unique<QuadDecoder>(book_, params_.recovery.decode);
  if (board) {
    std::shared_ptr<const Codebook> b = book_;
    if (!b) throw Error("a board needs the markers' dictionary");
    board_ = std::make_unique<BoardRecovery>(*board, b, params_.recovery);
  }
}

void MarkerTracker::reset() {
  tracks_.clear();
  have_h_ = have_prev_h_ = false;
  stats_ = {};
  unfollowed_ = 0;
  tile_ = 0;
  if (acquirer_) acquirer_->reset();
}

bool MarkerTracker::board_homography(cv::Matx33d &h) const {
  if (!have_h_) return false;
  h = h_;
  return true;
}

MarkerTracker::Track *MarkerTracker::find(int id) {
  for (auto &t : tracks_)
    if (t.id == id) return &t;
  return nullptr;
}

Quad MarkerTracker::predict(const Track &t) const {
  Quad q;
  for (int k = 0; k < 4; ++k) q[k] = t.corners[k] + t.velocity[k];
  return q;
}

void MarkerTracker::ensure_quad(imgproc::LazyLuma &luma, const Quad &q) const {
  float x0 = q[0].x, x1 = x0, y0 = q[0].y, y1 = y0;
  for (const auto &p : q) {
    if (!std::isfinite(p.x) || !std::isfinite(p.y)) return;
    x0 = std::min(x0, p.x), x1 = std::max(x1, p.x);
    y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
  }
  const float m = (float) (0.2 * mean_side(q) + 4);
  const cv::Rect frame(0, 0, luma.mat().cols, luma.mat().rows);
  if (x1 + m < 0 || y1 + m < 0 || x0 - m > frame.width || y0 - m > frame.height) return;
  luma.ensure(cv::Rect(cv::Point((int) std::floor(x0 - m), (int) std::floor(y0 - m)),
                       cv::Point((int) std::ceil(x1 + m) + 1, (int) std::ceil(y1 + m) + 1)) & frame);
}

void MarkerTracker::store_patch(imgproc::LazyLuma &luma, Track &t) {
  if (!params_.optical_flow) return;
  const cv::Mat &gray = luma.mat();
  float x0 = t.corners[0].x, x1 = x0, y0 = t.corners[0].y, y1 = y0;
  for (const auto &p : t.corners) {
    x0 = std::min(x0, p.x), x1 = std::max(x1, p.x);
    y0 = std::min(y0, p.y), y1 = std::max(y1, p.y);
  }
  const float m = (float) (0.5 * mean_side(t.corners) + params_.flow_window);
  cv::Rect r(cv::Point((int) std::floor(x0 - m), (int) std::floor(y0 - m)),
             cv::Point((int) std::ceil(x1 + m) + 1, (int) std::ceil(y1 + m) + 1));
  r &= cv::Rect(0, 0, gray.cols, gray.rows);
  if (r.width < 8 || r.height < 8) {
    t.patch.release();
    return;
  }
  luma.ensure(r);
  gray(r).copyTo(t.patch);  // reallocates only when the size changes
  t.patch_origin = r.tl();
}

bool MarkerTracker::follow(imgproc::LazyLuma &luma, Track &t, const Quad &guess, Quad &out) {
  if (t.patch.empty()) return false;
  const cv::Mat &gray = luma.mat();
  const cv::Rect r(t.patch_origin, t.patch.size());
  if ((r & cv::Rect(0, 0, gray.cols, gray.rows)) != r) return false;
  luma.ensure(r);
  const cv::Mat cur = gray(r);  // a view
  const cv::Point2f o((float) r.x, (float) r.y);
  p0_.resize(4);
  p1_.resize(4);
  for (int k = 0; k < 4; ++k) {
    p0_[k] = t.corners[k] - o;
    p1_[k] = guess[k] - o;
  }
  const cv::Size win(params_.flow_window, params_.flow_window);
  const cv::TermCriteria crit(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03);
  cv::calcOpticalFlowPyrLK(t.patch, cur, p0_, p1_, status_, err_, win, params_.flow_levels, crit,
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  pb_ = p0_;
  cv::calcOpticalFlowPyrLK(cur, t.patch, p1_, pb_, status_b_, err_, win, params_.flow_levels, crit,
                           cv::OPTFLOW_USE_INITIAL_FLOW);
  for (int k = 0; k < 4; ++k) {
    if (!status_[k] || !status_b_[k]) return false;
    if (cv::norm(pb_[k] - p0_[k]) > params_.max_flow_error) return false;
    out[k] = p1_[k] + o;
  }
  // Still a plausible marker: convex, clockwise, not grown or shrunk by more than 30 %.
  if (!convex_clockwise(out)) return false;
  const double ratio = area(out) / std::max(1e-6, area(t.corners));
  return ratio > 0.5 && ratio < 2.0;
}

bool MarkerTracker::expected_place(imgproc::LazyLuma &luma, size_t i, Quad &place) {
  const Marker &m = accepted_[i];
  // The board's homography of the other detections: those on their edges when two or more
  // are, else all of them (RANSAC drops the ones off the board).
  if (board_ && board_->board().markers.count(m.id)) {
    for (int pass = 0; pass < 2; ++pass) {
      others_.clear();
      for (size_t j = 0; j < accepted_.size(); ++j)
        if (j != i && (pass == 1 || snapped_[j]) && board_->board().markers.count(accepted_[j].id))
          others_.push_back(accepted_[j]);
      if (others_.size() < 2) continue;
      cv::Matx33d h;
      if (board_->fit(others_, h, nullptr) && board_->predict(h, m.id, place)) return true;
      break;
    }
  }
  // Its track seen in the last frame, followed by optical flow.
  Track *t = find(m.id);
  return t && t->age == 0 && params_.optical_flow && follow(luma, *t, predict(*t), place);
}

void MarkerTracker::correct_unsnapped(imgproc::LazyLuma &luma) {
  const cv::Mat &gray = luma.mat();
  size_t n = 0;
  for (size_t i = 0; i < accepted_.size(); ++i) {
    Marker &m = accepted_[i];
    bool keep = true;
    Quad place;
    if (!snapped_[i] && expected_place(luma, i, place) && inside(place, gray, 2.f) && convex_clockwise(place)) {
      ensure_quad(luma, place);
      Marker c = m;
      c.corners = place;
      if (snap_to_edges(gray, *decoder_, m.id, params_.recovery.edge_search_cells, c)) {
        c.flags = m.flags;
        m = c;
        ++stats_.corrected;
      } else if (params_.reject_off_cells > 0 &&
                 max_corner_distance(m.corners, place) >
                     params_.reject_off_cells * mean_side(place) / decoder_->codebook()->grid()) {
        keep = false;
        ++stats_.rejected;
      }
    }
    if (keep) {
      if (n != i) accepted_[n] = accepted_[i], snapped_[n] = snapped_[i];
      ++n;
    }
  }
  accepted_.resize(n);
  snapped_.resize(n);
}

void MarkerTracker::update(const cv::Mat &gray, const std::vector<Quad> &rejected, Markers &markers,
                           std::vector<Quad> *predicted) {
  plane_.set_plane(gray);
  update(plane_, rejected, markers, predicted);
}

void MarkerTracker::set_acquirer(std::unique_ptr<MarkerDetector> acquirer) {
  acquirer_ = std::move(acquirer);
  default_dict_.reset();
  acquirer_retry_.reset();
  if (acquirer_ && book_) acquirer_retry_ = std::make_unique<RejectedRetry>(book_);
}

void MarkerTracker::set_default_acquirer(cv::Ptr<cv::aruco::Dictionary> dict) {
  set_acquirer(nullptr);
  default_dict_ = std::move(dict);
  acquirer_frame_ = cv::Size();
}

cv::Rect MarkerTracker::tile_rect(cv::Size frame, int k) const {
  const int nx = std::max(1, params_.acquire_tiles_x), ny = std::max(1, params_.acquire_tiles_y);
  const int ox = nx > 1 ? (int) std::lround(params_.acquire_overlap * frame.width) : 0;
  const int oy = ny > 1 ? (int) std::lround(params_.acquire_overlap * frame.height) : 0;
  const int w = std::min(frame.width, (frame.width + (nx - 1) * ox + nx - 1) / nx);
  const int h = std::min(frame.height, (frame.height + (ny - 1) * oy + ny - 1) / ny);
  const int i = k % nx, j = (k / nx) % ny;
  // Evenly spread, the last flush with the frame's edge; every tile the same size.
  const int x = nx > 1 ? (int) std::lround((double) i * (frame.width - w) / (nx - 1)) : 0;
  const int y = ny > 1 ? (int) std::lround((double) j * (frame.height - h) / (ny - 1)) : 0;
  return cv::Rect(x, y, w, h);
}

void MarkerTracker::acquire(imgproc::LazyLuma &luma, Markers &markers) {
  if (!acquirer_ && !default_dict_) return;
  const pose::Board &board = board_->board();
  int on_board = 0;
  for (const Marker &m : markers) on_board += board.markers.count(m.id) > 0;
  if (have_h_ || on_board >= params_.acquire_min) {  // followed, or found anyway
    unfollowed_ = 0;
    return;
  }
  if (unfollowed_++ % std::max(1, params_.acquire_every) != 0) return;
  const cv::Mat &gray = luma.mat();
  cv::Rect roi(0, 0, gray.cols, gray.rows);
  if (default_dict_) {
    if (acquirer_frame_ != gray.size() || !acquirer_) {
      // uwaruco on a tile: its lengths scaled as for the whole frame (windows, perimeters).
      const cv::Rect t = tile_rect(gray.size(), 0);
      const double frame_side = std::max(gray.cols, gray.rows), tile_side = std::max(t.width, t.height);
      UwArucoParams ap;
      ap.threshold_constant = params_.acquire_threshold_constant;
      ap.threshold_windows = params_.acquire_windows;
      ap.reference_side = std::max(16, (int) std::lround(ap.reference_side * tile_side / frame_side));
      ap.max_search_side = std::max(16, (int) std::lround(params_.acquire_search_scale * tile_side));
      ap.min_marker_perimeter_rate *= frame_side / tile_side;
      ap.max_marker_perimeter_rate *= frame_side / tile_side;
      ap.feedback = false;  // (a mask from another tile's markers)
      ap.fixed_noise_threshold = params_.acquire_noise_threshold;
      ap.search_blur = params_.acquire_blur;
      acquirer_ = std::make_unique<UwArucoDetector>(default_dict_, ap);
      acquirer_retry_.reset();
      if (book_ && params_.acquire_retry) acquirer_retry_ = std::make_unique<RejectedRetry>(book_);
      acquirer_frame_ = gray.size();
    }
    roi = tile_rect(gray.size(), tile_);
  }
  luma.ensure(roi);
  stats_.searched = true;
  stats_.searched_rect = roi;
  acquired_.clear();
  const cv::Mat view = gray(roi);
  acquirer_->detect(view, acquired_);
  if (acquirer_retry_ && !acquirer_->rejected().empty()) acquirer_retry_->retry(view, acquirer_->rejected(), acquired_);
  const cv::Point2f origin((float) roi.x, (float) roi.y);
  for (Marker &m : acquired_)
    for (auto &c : m.corners) c += origin;
  ++tile_;
  // The board's markers of both, one per id (a detection first), fitted by one homography.
  fit_set_.clear();
  for (const Marker &m : markers)
    if (board.markers.count(m.id)) fit_set_.push_back(m);
  const size_t detected = fit_set_.size();
  for (const Marker &m : acquired_) {
    if (!board.markers.count(m.id)) continue;
    bool have = false;
    for (const Marker &f : fit_set_) have = have || f.id == m.id;
    if (!have) fit_set_.push_back(m);
  }
  if ((int) fit_set_.size() < params_.acquire_min || fit_set_.size() == detected) return;
  p0_.clear();
  p1_.clear();
  double side = 0;
  for (const Marker &m : fit_set_) {
    const auto &c3 = board.markers.at(m.id);
    for (int k = 0; k < 4; ++k) {
      p0_.emplace_back(c3[k].x, c3[k].y);
      p1_.push_back(m.corners[k]);
    }
    side += mean_side(m.corners);
  }
  side /= fit_set_.size();
  const double tol = params_.acquire_tolerance * side;
  cv::Mat mask;
  const cv::Mat H = cv::findHomography(p0_, p1_, cv::RANSAC, tol, mask, 500, 0.995);
  if (H.empty()) return;
  const cv::Matx33d h(H.ptr<double>());
  // Every corner of a marker within the tolerance of the fit: an inlier.
  keep_.assign(fit_set_.size(), 0);
  int inliers = 0;
  for (size_t j = 0; j < fit_set_.size(); ++j) {
    bool fits = true;
    for (int k = 0; k < 4; ++k) {
      const cv::Vec3d q = h * cv::Vec3d(p0_[4 * j + k].x, p0_[4 * j + k].y, 1);
      const cv::Point2f e = cv::Point2f((float) (q[0] / q[2]), (float) (q[1] / q[2])) - p1_[4 * j + k];
      fits = fits && std::hypot(e.x, e.y) <= tol;
    }
    keep_[j] = fits;
    inliers += fits;
  }
  if (inliers < params_.acquire_min) return;
  for (size_t j = detected; j < fit_set_.size(); ++j) {
    if (!keep_[j]) continue;
    Marker m = fit_set_[j];
    m.flags |= kMarkerRecovered;
    markers.push_back(m);
    stats_.acquired++;
  }
}

void MarkerTracker::update(imgproc::LazyLuma &luma, const std::vector<Quad> &rejected, Markers &markers,
                           std::vector<Quad> *predicted) {
  const cv::Mat &gray = luma.mat();
  CV_Assert(gray.type() == CV_8UC1);
  stats_ = {};
  if (predicted) predicted->clear();
  if ((acquirer_ || default_dict_) && board_) acquire(luma, markers);
  keep_.assign(markers.size(), 1);

  // 1. Detections of ids not on the board; a second detection of one id (the one nearer
  // its prediction, else the more confident, stays).
  for (size_t i = 0; i < markers.size(); ++i) {
    if (board_ && params_.reject_off_board && !board_->board().markers.count(markers[i].id)) keep_[i] = 0;
  }
  for (size_t i = 0; i < markers.size(); ++i)
    for (size_t j = i + 1; j < markers.size(); ++j) {
      if (!keep_[i] || !keep_[j] || markers[i].id != markers[j].id) continue;
      const Track *t = find(markers[i].id);
      double ei = -markers[i].confidence, ej = -markers[j].confidence;
      if (t) {
        const Quad p = predict(*t);
        ei = max_corner_distance(markers[i].corners, p);
        ej = max_corner_distance(markers[j].corners, p);
      }
      keep_[ei <= ej ? j : i] = 0;
    }

  // 2. Motion: against the median motion of the detections whose track was seen last frame.
  {
    std::vector<float> dx, dy;
    for (size_t i = 0; i < markers.size(); ++i) {
      const Track *t = keep_[i] ? find(markers[i].id) : nullptr;
      if (!t || t->age != 0) continue;
      const cv::Point2f d = centre(markers[i].corners) - centre(t->corners);
      dx.push_back(d.x);
      dy.push_back(d.y);
    }
    if (dx.size() >= 3) {
      std::vector<float> sx = dx, sy = dy;
      std::nth_element(sx.begin(), sx.begin() + sx.size() / 2, sx.end());
      std::nth_element(sy.begin(), sy.begin() + sy.size() / 2, sy.end());
      const cv::Point2f med(sx[sx.size() / 2], sy[sy.size() / 2]);
      for (size_t i = 0; i < markers.size(); ++i) {
        const Track *t = keep_[i] ? find(markers[i].id) : nullptr;
        if (!t || t->age != 0) continue;
        const cv::Point2f d = centre(markers[i].corners) - centre(t->corners) - med;
        if (cv::norm(d) > params_.jump_tolerance * mean_side(t->corners) + 2.0) keep_[i] = 0;
      }
    }
  }

  // 3. The board: detections off its homography are rejected (a fit of at least 3 markers
  // decides; with 2 the previous frame's board motion must confirm one of them).
  accepted_.clear();
  for (size_t i = 0; i < markers.size(); ++i)
    if (keep_[i]) accepted_.push_back(markers[i]);
  stats_.rejected = (int) (markers.size() - accepted_.size());
  // The detections' corners on their border edges: a thresholded blurred square is found
  // smaller than it is (1 px of its half-diagonal at 40 px in env1/env3/env4: the pose 3 %
  // too far), and a corner under a glove or a fish is off. Kept as detected when the edges
  // do not fit or the marker does not decode on them.
  snapped_.assign(accepted_.size(), 0);
  if (params_.snap_detections && decoder_) {
    for (size_t i = 0; i < accepted_.size(); ++i) {
      Marker &m = accepted_[i];
      ensure_quad(luma, m.corners);
      if (inside(m.corners, gray, 2.f) && convex_clockwise(m.corners) &&
          snap_to_edges(gray, *decoder_, m.id, params_.recovery.edge_search_cells, m)) {
        snapped_[i] = 1;
        ++stats_.snapped;
      }
    }
    if (params_.correct_unsnapped) correct_unsnapped(luma);
  }
  have_prev_h_ = have_h_;
  prev_h_ = h_;
  have_h_ = false;
  if (board_) {
    int on_board = 0;
    for (const auto &m : accepted_) on_board += board_->board().markers.count(m.id) ? 1 : 0;
    cv::Matx33d h;
    if (on_board >= 1 && board_->fit(accepted_, h, &outliers_)) {
      if (on_board >= 3 && !outliers_.empty()) {
        for (auto it = outliers_.rbegin(); it != outliers_.rend(); ++it) accepted_.erase(accepted_.begin() + *it);
        stats_.rejected += (int) outliers_.size();
        board_->fit(accepted_, h, nullptr);
      } else if (on_board == 2 && !outliers_.empty() && have_prev_h_) {
        // Two that disagree: keep the one where the last frame's board says.
        for (auto it = outliers_.rbegin(); it != outliers_.rend(); ++it) {
          Quad q;
          const Marker &m = accepted_[*it];
          if (board_->predict(prev_h_, m.id, q) && max_corner_distance(q, m.corners) > mean_side(q) * 0.5) {
            accepted_.erase(accepted_.begin() + *it);
            ++stats_.rejected;
          }
        }
        board_->fit(accepted_, h, nullptr);
      }
      h_ = h;
      have_h_ = true;
    } else if (have_prev_h_) {
      // No board marker detected: the board's last homography (the tracks' velocity moves
      // the markers themselves).
      h_ = prev_h_;
      have_h_ = false;
    }
    // Board markers not detected: decoded at their predicted places.
    if (have_h_ && decoder_) {
      // (The luma where the missing markers must be, and the detector's rejected quads.)
      for (const auto &bm : board_->board().markers) {
        bool present = false;
        for (const auto &m : accepted_) present = present || m.id == bm.first;
        Quad q;
        if (!present && board_->predict(h_, bm.first, q)) ensure_quad(luma, q);
      }
      for (const Quad &q : rejected) ensure_quad(luma, q);
      stats_.recovered = board_->recover(gray, accepted_, rejected);
    }
  }
  stats_.detected = (int) accepted_.size() - stats_.recovered;

  // 4. Tracks not seen this frame: decoded again, else followed, else only predicted.
  const size_t n_found = accepted_.size();
  for (Track &t : tracks_) {
    bool seen = false;
    for (size_t i = 0; i < n_found && !seen; ++i) seen = accepted_[i].id == t.id;
    if (seen) continue;
    Quad guess = predict(t);
    Quad on_board;
    const bool board_says = board_ && have_h_ && board_->predict(h_, t.id, on_board);
    if (board_says) guess = on_board;
    if (t.age + 1 > params_.max_age) {
      t.age = params_.max_age + 1;  // expires below
      continue;
    }
    // Its corners followed by optical flow first (they follow scale and motion); a followed
    // board marker must still fit the board where the board is seen.
    Quad flowed;
    bool flow_ok = params_.optical_flow && follow(luma, t, guess, flowed);
    if (flow_ok && board_says &&
        max_corner_distance(flowed, on_board) > params_.recovery.fit_tolerance * mean_side(on_board) * 2)
      flow_ok = false;
    // Decoded again where this frame places it: the flow's quad, the board's, or (no flow)
    // the constant-velocity prediction of a marker seen in the last frame. An older
    // prediction is no place: a marker decoded there would have stale corners.
    const bool placed = flow_ok || board_says || (!params_.optical_flow && t.age == 0);
    Marker m;
    bool ok = false;
    const Quad &at = flow_ok ? flowed : guess;
    if (params_.redetect && decoder_ && placed && inside(at, gray, 1.f) && convex_clockwise(at)) {
      ensure_quad(luma, at);
      // Decoded where the flow or the board says, reported on its own edges only (a corner
      // the flow dragged along a glove or a fish is not the marker's).
      if (decoder_->decode_id(gray, at, t.id, true, m) &&
          (!params_.recovery.fit_edges ||
           snap_to_edges(gray, *decoder_, t.id, params_.recovery.edge_search_cells, m))) {
        if (params_.recovery.refine_corners)
          refine_decoded_corners(gray, *decoder_, t.id, params_.recovery.refine_window_rate, m, refine_);
        m.flags |= kMarkerRecovered;
        ++stats_.redetected;
        ok = true;
      }
    }
    if (!ok && flow_ok) {
      m = Marker();
      m.id = t.id;
      m.corners = flowed;
      m.hamming = t.hamming;
      m.confidence = (float) (t.confidence * std::pow(params_.confidence_decay, t.age + 1));
      m.flags = kMarkerTracked;
      ++stats_.flowed;
      ok = true;
    }
    if (ok) {
      accepted_.push_back(m);
    } else {
      ++stats_.predicted;
      if (predicted) predicted->push_back(guess);
    }
  }

  // 5. Tracks follow the output: velocity, age, patch.
  for (const Marker &m : accepted_) {
    Track *t = find(m.id);
    const bool decoded = !(m.flags & kMarkerTracked);
    if (!t) {
      tracks_.push_back(Track());
      t = &tracks_.back();
      t->id = m.id;
      t->corners = m.corners;
    }
    const int gap = t->age + 1;
    for (int k = 0; k < 4; ++k) {
      const cv::Point2f v = (m.corners[k] - t->corners[k]) * (1.0f / gap);
      t->velocity[k] = t->age == 0 || decoded ? v : t->velocity[k];
    }
    t->corners = m.corners;
    if (decoded) {
      t->age = 0;
      t->hamming = m.hamming;
      t->confidence = m.confidence;
    } else {
      ++t->age;
    }
    store_patch(luma, *t);
  }
  // Tracks neither found nor followed age; old ones go.
  for (Track &t : tracks_) {
    bool out = false;
    for (const Marker &m : accepted_) out = out || m.id == t.id;
    if (!out) {
      ++t.age;
      // The patch stays the last frame it was seen in; the flow starts from there.
      for (auto &v : t.velocity) v = {0.f, 0.f};
    }
  }
  tracks_.erase(std::remove_if(tracks_.begin(), tracks_.end(),
                               [&](const Track &t) { return t.age > params_.max_age; }),
                tracks_.end());
  markers.swap(accepted_);
}

}  // namespace uwar::detect
