#include "uwar/pose/pose_estimator.hpp"
#include "uwar/error.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/calib3d.hpp>

namespace uwar::pose {

double reprojection_rms(const std::vector<cv::Point3f> &obj, const std::vector<cv::Point2f> &img,
                        const cv::Vec3d &rvec, const cv::Vec3d &tvec, const Calibration &camera,
                        std::vector<cv::Point2f> &scratch) {
  if (obj.empty()) return 0;
  cv::projectPoints(obj, rvec, tvec, camera.camera_matrix, camera.distortion_mat(), scratch);
  double s = 0;
  for (size_t i = 0; i < obj.size(); ++i) {
    const cv::Point2f d = scratch[i] - img[i];
    s += d.x * d.x + d.y * d.y;
  }
  return std::sqrt(s / obj.size());
}

double rotation_angle_between(const cv::Vec3d &a, const cv::Vec3d &b) {
  cv::Matx33d ra, rb;
  cv::Rodrigues(a, ra);
  cv::Rodrigues(b, rb);
  const cv::Matx33d r = ra.t() * rb;
  const double c = std::clamp((cv::trace(r) - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c);
}

namespace {

bool finite_pose(const cv::Vec3d &r, const cv::Vec3d &t) {
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(r[k]) || !std::isfinite(t[k])) return false;
  return true;
}

cv::Vec4d to_quaternion(const cv::Vec3d &rvec) {
  const double angle = cv::norm(rvec);
  if (angle < 1e-12) return {1, 0, 0, 0};
  const cv::Vec3d axis = rvec / angle;
  const double s = std::sin(angle / 2);
  return {std::cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s};
}

cv::Vec3d from_quaternion(cv::Vec4d q) {
  q /= cv::norm(q);
  if (q[0] < 0) q = -q;
  const double s = std::sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (s < 1e-12) return {0, 0, 0};
  const double angle = 2 * std::atan2(s, q[0]);
  return cv::Vec3d(q[1], q[2], q[3]) * (angle / s);
}

}  // namespace

PoseEstimator::PoseEstimator(PoseSettings settings) : settings_(std::move(settings)) {
  if (!(settings_.marker_length > 0)) throw Error("marker-length must be positive");
  if (!(settings_.smoothing >= 0 && settings_.smoothing < 1)) throw Error("smoothing must be in [0, 1)");
}

void PoseEstimator::reset() {
  marker_tracks_.clear();
  board_tracks_.clear();
  frame_ = 0;
}

int PoseEstimator::choose(const std::vector<cv::Vec3d> &rvecs, const std::vector<double> &errors,
                          Track *track, bool *ambiguous) const {
  *ambiguous = false;
  if (rvecs.size() < 2) return 0;
  const bool close = errors[1] <= settings_.ambiguity_ratio * errors[0] + settings_.ambiguity_margin_px;
  if (!close) return 0;
  *ambiguous = true;
  if (!settings_.temporal_consistency || !track || track->chosen_frame < 0 ||
      frame_ - track->chosen_frame > settings_.forget_after_frames)
    return 0;
  const double a0 = rotation_angle_between(rvecs[0], track->raw_rvec);
  const double a1 = rotation_angle_between(rvecs[1], track->raw_rvec);
  return a1 < a0 ? 1 : 0;
}

void PoseEstimator::smooth(Track &track, cv::Vec3d &rvec, cv::Vec3d &tvec, const cv::Matx66d &information) const {
  const double a = settings_.smoothing;
  const bool fresh = track.last_frame < 0 || frame_ - track.last_frame > 1;
  if (a > 0 && !fresh) {
    // A large jump is a new situation, not noise: follow it at once.
    const double dist = cv::norm(tvec);
    const bool jump = rotation_angle_between(rvec, track.out_rvec) > 0.5 ||
                      cv::norm(tvec - track.out_tvec) > 0.2 * std::max(dist, 1e-6);
    if (!jump) {
      cv::Vec4d q0 = to_quaternion(track.out_rvec), q1 = to_quaternion(rvec);
      if (q0.dot(q1) < 0) q1 = -q1;
      rvec = from_quaternion(a * q0 + (1 - a) * q1);
      tvec = a * track.out_tvec + (1 - a) * tvec;
    }
  }
  if (settings_.filter == PoseFilterKind::one_euro) {
    if (fresh) track.filter.reset();
    track.filter.filter(time_, rvec, tvec);
  } else if (settings_.filter == PoseFilterKind::kalman) {
    if (fresh) track.kalman.reset();
    track.kalman.filter(time_, rvec, tvec, information);
  }
  track.out_rvec = rvec;
  track.out_tvec = tvec;
}

int PoseEstimator::board_of(const PoseInput &m) const {
  for (size_t b = 0; b < settings_.boards.size(); ++b) {
    const Board &board = settings_.boards[b];
    if (!board.family.empty() && !m.family.empty() && board.family != m.family) continue;
    if (board.markers.count(m.id)) return (int) b;
  }
  return -1;
}

bool PoseEstimator::solve_board(int b, const std::vector<int> &members, const std::vector<PoseInput> &markers,
                                const Calibration &camera, BoardPose &pose, std::vector<int> &inliers) {
  const Board &board = settings_.boards[b];
  inliers = members;
  Track &track = board_tracks_.try_emplace(b, settings_.filter_params, settings_.kalman_params).first->second;
  cv::Vec3d rvec, tvec;
  // A board of one or two markers whose ambiguity nothing resolves (both solutions fitting
  // alike, no recent pose to choose by): the angle between its solutions.
  double unresolved_angle = 0;
  for (;;) {
    obj_.clear();
    img_.clear();
    for (int i : inliers) {
      const auto &c3 = board.markers.at(markers[i].id);
      for (int k = 0; k < 4; ++k) {
        obj_.push_back(c3[k]);
        img_.push_back(markers[i].corners[k]);
      }
    }
    std::vector<cv::Vec3d> rv, tv;
    std::vector<double> err;
    rvecs_.clear();
    tvecs_.clear();
    try {
      if (board.planar) {
        // Planar: IPPE gives both solutions of the (weak, for small boards) ambiguity.
        cv::solvePnPGeneric(obj_, img_, camera.camera_matrix, camera.distortion_mat(), rvecs_, tvecs_,
                            false, cv::SOLVEPNP_IPPE);
      } else {
        cv::solvePnPGeneric(obj_, img_, camera.camera_matrix, camera.distortion_mat(), rvecs_, tvecs_,
                            false, obj_.size() >= 6 ? cv::SOLVEPNP_SQPNP : cv::SOLVEPNP_AP3P);
      }
    } catch (const cv::Exception &) {
      return false;
    }
    if (rvecs_.empty()) return false;
    for (size_t s = 0; s < rvecs_.size(); ++s) {
      cv::Vec3d r(rvecs_[s].ptr<double>()), t(tvecs_[s].ptr<double>());
      if (!finite_pose(r, t)) continue;
      if (obj_.size() > 4) cv::solvePnPRefineLM(obj_, img_, camera.camera_matrix, camera.distortion_mat(), r, t);
      if (!finite_pose(r, t)) continue;
      rv.push_back(r);
      tv.push_back(t);
      err.push_back(reprojection_rms(obj_, img_, r, t, camera, proj_));
    }
    if (rv.empty()) return false;
    if (rv.size() == 2 && err[1] < err[0]) {
      std::swap(rv[0], rv[1]);
      std::swap(tv[0], tv[1]);
      std::swap(err[0], err[1]);
    }
    bool ambiguous;
    const int pick = choose(rv, err, &track, &ambiguous);
    // (Closer than the choice's own test: the other solution fits within a quarter.)
    const bool by_track = settings_.temporal_consistency && track.chosen_frame >= 0 &&
                          frame_ - track.chosen_frame <= settings_.forget_after_frames;
    unresolved_angle = inliers.size() <= 2 && rv.size() > 1 && err[1] <= 1.25 * err[0] && !by_track
                           ? rotation_angle_between(rv[0], rv[1])
                           : 0.0;
    rvec = rv[pick];
    tvec = tv[pick];
    pose.rms = err[pick];
    if (inliers.size() < 3) break;
    // Per-marker RMS against this pose; drop the worst marker while it is an outlier.
    std::vector<double> per(inliers.size());
    cv::projectPoints(obj_, rvec, tvec, camera.camera_matrix, camera.distortion_mat(), proj_);
    for (size_t m = 0; m < inliers.size(); ++m) {
      double s = 0;
      for (int k = 0; k < 4; ++k) {
        const cv::Point2f d = proj_[4 * m + k] - img_[4 * m + k];
        s += d.x * d.x + d.y * d.y;
      }
      per[m] = std::sqrt(s / 4);
    }
    std::vector<double> sorted = per;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = std::max(settings_.outlier_px, 3 * sorted[sorted.size() / 2]);
    const size_t worst = std::max_element(per.begin(), per.end()) - per.begin();
    if (per[worst] <= limit) break;
    inliers.erase(inliers.begin() + worst);
  }
  if (!finite_pose(rvec, tvec)) return false;  // never reported (see the single markers)
  // obj_/img_ hold the last solve's (the inliers') corners.
  const cv::Matx66d info = pose_information(obj_, img_, rvec, tvec, camera.camera_matrix, camera.distortion_mat());
  pose.rotation_sigma = rotation_sigma(info);
  const cv::Vec3d chosen_r = rvec, chosen_t = tvec;
  smooth(track, rvec, tvec, info);
  track.last_frame = frame_;
  if (settings_.filter == PoseFilterKind::kalman) pose.rotation_sigma = track.kalman.rotation_sigma();
  // Its rotation is uncertain by half the distance between the solutions at least, whatever
  // the local curvature says.
  pose.rotation_sigma = std::max(pose.rotation_sigma, unresolved_angle / 2);
  if (settings_.board_max_rotation_sigma > 0 && pose.rotation_sigma > settings_.board_max_rotation_sigma)
    return false;  // not pinned: not reported, nor a reference for the next frame's ambiguity
  track.raw_rvec = chosen_r;
  track.raw_tvec = chosen_t;
  track.chosen_frame = frame_;
  pose.board = b;
  pose.rvec = rvec;
  pose.tvec = tvec;
  pose.n_markers = (int) inliers.size();
  return true;
}

void PoseEstimator::estimate(const std::vector<PoseInput> &markers, const Calibration &camera,
                             std::vector<MarkerPose> &out, std::vector<BoardPose> &boards, double time_s) {
  time_ = time_s >= 0 ? time_s : frame_ / 30.0;
  out.assign(markers.size(), MarkerPose());
  boards.clear();
  std::vector<int> board_index(markers.size(), -1);
  std::map<int, std::vector<int>> members;
  for (size_t i = 0; i < markers.size(); ++i) {
    board_index[i] = board_of(markers[i]);
    if (board_index[i] >= 0) members[board_index[i]].push_back((int) i);
  }

  // Single markers (also those of a board: each carries its own pose too).
  for (size_t i = 0; i < markers.size(); ++i) {
    const PoseInput &m = markers[i];
    double len = settings_.marker_length;
    if (board_index[i] >= 0) {
      const auto &c3 = settings_.boards[board_index[i]].markers.at(m.id);
      len = cv::norm(c3[1] - c3[0]);
    } else {
      auto it = settings_.marker_lengths.find(m.id);
      if (it != settings_.marker_lengths.end()) len = it->second;
    }
    const float h = (float) (len / 2);
    obj_.assign({cv::Point3f(-h, h, 0), cv::Point3f(h, h, 0), cv::Point3f(h, -h, 0), cv::Point3f(-h, -h, 0)});
    img_.assign(m.corners.begin(), m.corners.end());
    rvecs_.clear();
    tvecs_.clear();
    try {
      cv::solvePnPGeneric(obj_, img_, camera.camera_matrix, camera.distortion_mat(), rvecs_, tvecs_, false,
                          cv::SOLVEPNP_IPPE_SQUARE);
    } catch (const cv::Exception &) {
      continue;  // degenerate quad: no pose
    }
    if (rvecs_.empty()) continue;
    std::vector<cv::Vec3d> rv, tv;
    std::vector<double> err;
    for (size_t s = 0; s < rvecs_.size(); ++s) {
      const cv::Vec3d r(rvecs_[s].ptr<double>()), t(tvecs_[s].ptr<double>());
      if (!finite_pose(r, t)) continue;
      rv.push_back(r);
      tv.push_back(t);
      err.push_back(reprojection_rms(obj_, img_, r, t, camera, proj_));
    }
    // IPPE_SQUARE fails on a square seen exactly face-on (an axis-aligned contour quad): it
    // returns the marker turned away, every corner a side from its projection (IPPE on the
    // plane too). A solution that far off is solved again by SQPnP; when SQPnP fits no better
    // (a marker that is only noisy, a rough calibration) IPPE's solutions stay, as before.
    double side = 0;
    for (int k = 0; k < 4; ++k) side += cv::norm(img_[k] - img_[(k + 1) % 4]) / 4;
    const double worst_fit = std::max(settings_.outlier_px, 0.1 * side);
    if (!rv.empty() && *std::min_element(err.begin(), err.end()) > worst_fit) {
      std::vector<cv::Vec3d> rv0 = rv, tv0 = tv;  // the rare case: copies are fine here
      std::vector<double> err0 = err;
      rv.clear(), tv.clear(), err.clear();
      rvecs_.clear();
      tvecs_.clear();
      try {
        cv::solvePnPGeneric(obj_, img_, camera.camera_matrix, camera.distortion_mat(), rvecs_, tvecs_, false,
                            cv::SOLVEPNP_SQPNP);
      } catch (const cv::Exception &) {
        rvecs_.clear();  // no SQPnP solution: IPPE's stay
        tvecs_.clear();
      }
      for (size_t s = 0; s < rvecs_.size(); ++s) {
        const cv::Vec3d r(rvecs_[s].ptr<double>()), t(tvecs_[s].ptr<double>());
        const double e = finite_pose(r, t) ? reprojection_rms(obj_, img_, r, t, camera, proj_) : HUGE_VAL;
        if (!(e <= worst_fit)) continue;
        rv.push_back(r);
        tv.push_back(t);
        err.push_back(e);
      }
      if (rv.empty()) rv.swap(rv0), tv.swap(tv0), err.swap(err0);
    }
    if (rv.empty()) continue;
    if (rv.size() == 2 && err[1] < err[0]) {
      std::swap(rv[0], rv[1]);
      std::swap(tv[0], tv[1]);
      std::swap(err[0], err[1]);
    }
    Track &track = marker_tracks_.try_emplace({m.family, m.id}, settings_.filter_params, settings_.kalman_params).first->second;
    MarkerPose &p = out[i];
    const int pick = choose(rv, err, &track, &p.ambiguous);
    p.rvec = rv[pick];
    p.tvec = tv[pick];
    p.rms = err[pick];
    // Behind the camera, or not finite (a focal length like 1e-300 makes NaN, which the
    // test for "behind" alone would let through): no pose.
    if (!finite_pose(p.rvec, p.tvec) || !(p.tvec[2] > 0)) continue;
    track.raw_rvec = p.rvec;
    track.raw_tvec = p.tvec;
    track.chosen_frame = frame_;
    const cv::Matx66d info = settings_.filter == PoseFilterKind::kalman
        ? pose_information(obj_, img_, p.rvec, p.tvec, camera.camera_matrix, camera.distortion_mat())
        : cv::Matx66d::zeros();
    smooth(track, p.rvec, p.tvec, info);
    track.last_frame = frame_;
    p.ok = true;
  }

  for (auto &entry : members) {
    BoardPose pose;
    std::vector<int> inliers;
    if (!solve_board(entry.first, entry.second, markers, camera, pose, inliers)) continue;
    for (int i : inliers) out[i].board = entry.first;
    boards.push_back(pose);
  }

  // Forget markers long unseen so the maps stay small.
  for (auto it = marker_tracks_.begin(); it != marker_tracks_.end();)
    it = frame_ - it->second.last_frame > settings_.forget_after_frames ? marker_tracks_.erase(it) : std::next(it);
  ++frame_;
}

}  // namespace uwar::pose
