// Marker and board poses from detected corners: IPPE for squares (both solutions, the
// two-fold ambiguity resolved by reprojection error and consistency over time), boards from
// all their visible corners with outlier markers removed, optional temporal smoothing.
#pragma once

#include <map>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/pose/board.hpp"
#include "uwar/pose/calibration.hpp"
#include "uwar/pose/pose_filter.hpp"

namespace uwar::pose {

enum class PoseFilterKind {
  none,
  one_euro,  // PoseFilter: the same smoothing in every direction, cutoff rising with the speed
  kalman,    // PoseKalman: smoothing where the corners do not pin the pose (its covariance)
};

struct PoseSettings {
  double marker_length = 0.19;            // metres, markers not on a board
  std::map<int, double> marker_lengths;   // per id, overrides marker_length
  std::vector<Board> boards;
  // Resolve the ambiguity by the previous frame's rotation when both solutions fit.
  bool temporal_consistency = true;
  // The two solutions "fit equally" when the worse RMS <= ratio * better + margin_px.
  double ambiguity_ratio = 2.0, ambiguity_margin_px = 0.5;
  // A board's marker is an outlier when its RMS exceeds max(outlier_px, 3 x median).
  double outlier_px = 3.0;
  // Exponential smoothing weight of the previous pose, 0 = off, in [0, 1).
  double smoothing = 0.0;
  int forget_after_frames = 15;           // temporal state of an unseen marker expires
  // A board pose whose rotation is pinned worse than this (rad, one standard deviation of its
  // worst direction; with the Kalman filter the filtered pose's) is not reported: a far board
  // posed from one or two small markers, or both solutions of its ambiguity fitting alike,
  // is degrees off. 0: every board pose reported.
  double board_max_rotation_sigma = 2.5 * CV_PI / 180;
  // Temporal filter on every reported pose (marker and board), off by default.
  PoseFilterKind filter = PoseFilterKind::none;
  PoseFilterParams filter_params;
  PoseKalmanParams kalman_params;
};

struct PoseInput {
  int id = -1;
  std::string family;
  std::array<cv::Point2f, 4> corners{};
};

struct MarkerPose {
  bool ok = false;
  cv::Vec3d rvec, tvec;
  double rms = 0;
  int board = -1;         // index into settings.boards, -1 for none
  bool ambiguous = false; // both IPPE solutions fitted; chosen by the previous pose
};

struct BoardPose {
  int board = -1;
  cv::Vec3d rvec, tvec;
  int n_markers = 0;      // inliers used
  double rms = 0;
  // Standard deviation (rad) of the worst-pinned direction of the rotation, from the
  // corners' Jacobian and residuals (pose_information); with the Kalman filter, the
  // filtered pose's.
  double rotation_sigma = 0;
};

class PoseEstimator {
 public:
  explicit PoseEstimator(PoseSettings settings);
  const PoseSettings &settings() const { return settings_; }
  void reset();
  // One frame. out[i] belongs to markers[i]; boards gets one entry per board seen.
  // time_s: the frame's time in seconds (for the filter); negative: frame count / 30 fps.
  void estimate(const std::vector<PoseInput> &markers, const Calibration &camera,
                std::vector<MarkerPose> &out, std::vector<BoardPose> &boards, double time_s = -1);

 private:
  struct Track {
    explicit Track(const PoseFilterParams &p = {}, const PoseKalmanParams &k = {}) : filter(p), kalman(k) {}
    cv::Vec3d raw_rvec, raw_tvec;    // last chosen solution reported, for the ambiguity
    long long chosen_frame = -1;     // the frame it was reported in
    cv::Vec3d out_rvec, out_tvec;    // last reported (smoothed) pose
    long long last_frame = -1;
    PoseFilter filter;
    PoseKalman kalman;
  };
  // Picks among candidate solutions (sorted by RMS) using the track; updates it.
  int choose(const std::vector<cv::Vec3d> &rvecs, const std::vector<double> &errors, Track *track,
             bool *ambiguous) const;
  void smooth(Track &track, cv::Vec3d &rvec, cv::Vec3d &tvec, const cv::Matx66d &information) const;
  int board_of(const PoseInput &m) const;
  bool solve_board(int b, const std::vector<int> &members, const std::vector<PoseInput> &markers,
                   const Calibration &camera, BoardPose &pose, std::vector<int> &inliers);

  PoseSettings settings_;
  long long frame_ = 0;
  double time_ = 0;  // this frame's, seconds
  std::map<std::pair<std::string, int>, Track> marker_tracks_;
  std::map<int, Track> board_tracks_;
  // scratch, reused across frames
  std::vector<cv::Point3f> obj_;
  std::vector<cv::Point2f> img_, proj_;
  std::vector<cv::Mat> rvecs_, tvecs_;
};

// RMS distance in pixels between the projection of obj by (rvec, tvec) and img.
double reprojection_rms(const std::vector<cv::Point3f> &obj, const std::vector<cv::Point2f> &img,
                        const cv::Vec3d &rvec, const cv::Vec3d &tvec, const Calibration &camera,
                        std::vector<cv::Point2f> &scratch);
// Angle in radians between two rotations given as Rodrigues vectors.
double rotation_angle_between(const cv::Vec3d &a, const cv::Vec3d &b);

}  // namespace uwar::pose
