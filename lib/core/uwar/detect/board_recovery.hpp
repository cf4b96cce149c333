// Board-aware recovery, for every detector: once some markers of a known planar board are
// found, the board's homography predicts where the others must be, and they are decoded
// there, from the quads the detector rejected near the prediction, else by sampling the
// predicted quad itself with relaxed thresholds (the idea of OpenCV's
// refineDetectedMarkers). Also the board's consistency check: found markers that do not
// fit the homography of the others.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/marker.hpp"
#include "uwar/pose/board.hpp"
#include "uwar/detect/quad_decoder.hpp"

namespace uwar::detect {

struct RecoveryParams {
  // Found board markers needed before the others are predicted (one marker's four corners
  // already give a homography; two make it robust and checkable).
  int min_found = 1;
  // A found marker fits the board when each corner lies within this fraction of its side
  // (of the marker's mean side length) from the homography's projection.
  double fit_tolerance = 0.15;
  // A rejected quad is taken for a predicted one when each corner lies within this fraction
  // of the predicted side.
  double match_tolerance = 0.3;
  // Sample predicted quads directly (when no rejected quad matched).
  bool sample_predicted = true;
  // Snap sampled corners to the image with cv::cornerSubPix (half-window: this fraction of
  // a cell, at least 2 px); kept only when the marker still decodes on them.
  bool refine_corners = true;
  double refine_window_rate = 0.5;
  // A sampled predicted quad is reported only on its own border edges (fit_quad_edges,
  // searched this many cells either way, then 0.3 cells around the first fit).
  bool fit_edges = true;
  double edge_search_cells = 1.0;
  // Predicted markers with a side below this many pixels per cell are not tried.
  double min_cell_px = 2.0;
  // Second-look thresholds (uwar::relaxed_decode_params()).
  QuadDecodeParams decode = relaxed_decode_params();
};

class BoardRecovery {
 public:
  // Throws uwar::Error when the board is not planar or has no marker in the codebook.
  BoardRecovery(pose::Board board, std::shared_ptr<const Codebook> book, const RecoveryParams &params = {});

  // The homography from board coordinates (metres, X right, Y up) to the image, fitted on
  // the markers of `markers` that belong to the board. Markers that do not fit it are
  // listed in *outliers (indices into markers) when given. False with too few markers.
  bool fit(const Markers &markers, cv::Matx33d &h, std::vector<int> *outliers = nullptr);
  // The image quad of board marker `id` under h (ArUco order). False when id is not on it.
  bool predict(const cv::Matx33d &h, int id, Quad &quad) const;
  // The board's markers missing from `markers`, decoded at their predicted places and
  // appended with kMarkerRecovered (found ones are never changed). Returns how many.
  int recover(const cv::Mat &gray, Markers &markers, const std::vector<Quad> &rejected);

  const pose::Board &board() const { return board_; }
  QuadDecoder &decoder() { return decoder_; }
  const RecoveryParams &params() const { return params_; }

 private:
  bool decode_at(const cv::Mat &gray, int id, const Quad &predicted, const std::vector<Quad> &rejected,
                 Marker &out);
  bool on_edges(const cv::Mat &gray, int id, Marker &m);

  pose::Board board_;
  RecoveryParams params_;
  QuadDecoder decoder_;
  // Scratch.
  std::vector<cv::Point2f> src_, dst_;
  std::vector<int> members_;
  std::vector<unsigned char> inlier_mask_;
  std::vector<cv::Point2f> refine_;
};

// Snaps the corners of marker m (decoded as `id` on them) to the image with cv::cornerSubPix,
// half-window window_rate of a cell (at least 2 px); m takes the refined corners only when
// each moved at most the half-window and the marker still decodes on them no worse. True
// when refined. scratch: reused storage.
bool refine_decoded_corners(const cv::Mat &gray, QuadDecoder &decoder, int id, double window_rate, Marker &m,
                            std::vector<cv::Point2f> &scratch);

// Snaps a marker's quad to its four border edges: each side is searched along its normal,
// within search_cells cells either way, at `samples` places for the strongest dark-inside to
// bright-outside step (at least min_step grey levels over two pixels); a line is fitted to
// each side's steps and the corners are the lines' intersections. `grid` is the marker's
// side in cells (border included). False when a side has too few steps (fewer than 5 of 8),
// its steps do not lie on a line (RMS above 1 px + 0.1 cell), or a corner would move more
// than search_cells cells: the quad is not where a marker's edges are. out may alias q.
// samples: 5 to 32. Allocates nothing.
bool fit_quad_edges(const cv::Mat &gray, const Quad &q, int grid, double search_cells, Quad &out,
                    double min_step = 4.0, int samples = 8);

// Marker m (decoded as `id` on its corners) moved onto its border edges (fit_quad_edges,
// search_cells then 0.3 cells) when it decodes there no worse; false (m unchanged) otherwise.
bool snap_to_edges(const cv::Mat &gray, QuadDecoder &decoder, int id, double search_cells, Marker &m);

// The board a detector's or uwtrack's `board` setting names: "none" or "" (no board),
// "baiae", "sheet" (uwar::preset_board), or "file" (the one board of `file`, a uwpose board
// file). Throws uwar::Error naming the bad value or file.
std::optional<pose::Board> named_board(const std::string &name, const std::string &file);

// The two boards' corners (board metres, X right, Y up) to the 2D points a homography maps.
inline cv::Point2f board_plane_point(const cv::Point3f &p) { return {p.x, p.y}; }

// Applies a homography to a point.
inline cv::Point2f apply_homography(const cv::Matx33d &h, const cv::Point2f &p) {
  const double w = h(2, 0) * p.x + h(2, 1) * p.y + h(2, 2);
  return {(float) ((h(0, 0) * p.x + h(0, 1) * p.y + h(0, 2)) / w),
          (float) ((h(1, 0) * p.x + h(1, 1) * p.y + h(1, 2)) / w)};
}

}  // namespace uwar::detect
