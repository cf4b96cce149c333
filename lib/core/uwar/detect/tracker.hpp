// Following markers across frames (uwtrack's algorithm): a track per id, predicted each
// frame at constant velocity (and by the board's homography when a board is known). A
// tracked marker missing in a frame is decoded again at its predicted place (relaxed
// thresholds), else its corners are followed by pyramidal Lucas-Kanade optical flow from
// the last frame for at most max_age frames, flagged kMarkerTracked with a decaying
// confidence. Detections that contradict the board's layout, the motion of the other
// markers, or another detection of their id are rejected.
//
// State kept between frames: per track its last corners and velocity, and the grey patch
// around it in the last frame (for the optical flow): never a whole frame.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/detect/board_recovery.hpp"
#include "uwar/detect/detector.hpp"
#include "uwar/imgproc/gray.hpp"
#include "uwar/marker.hpp"
#include "uwar/pose/board.hpp"
#include "uwar/detect/quad_decoder.hpp"

namespace uwar::detect {

struct TrackerParams {
  int max_age = 10;              // frames a marker missing from detection is carried
  double confidence_decay = 0.8; // per carried frame
  bool redetect = true;          // decode a missing marker at its predicted place
  bool optical_flow = true;      // else follow its corners by optical flow
  int flow_window = 21;          // Lucas-Kanade window side (pixels)
  int flow_levels = 2;           // pyramid levels above the patch
  double max_flow_error = 1.0;   // forward-backward error (pixels) a followed corner may have
  // A detection whose motion since the last frame differs from the median motion of the
  // others by more than this fraction of its side is rejected (needs 3 detections followed).
  double jump_tolerance = 0.5;
  // Move each detection's corners onto its border edges (uwar::detect::snap_to_edges).
  bool snap_detections = true;
  // A detection whose edges do not fit (snap failed: a corner a cell off, as a thresholded
  // corner merged with a dark bit or a glove) is looked at where the board's homography of
  // the other detections, else its track's optical flow, puts it: reported on the marker's
  // edges there when they fit and it decodes as itself (corrected), else rejected when its
  // corners are more than reject_off_cells cells from that place (0: never rejected).
  bool correct_unsnapped = true;
  double reject_off_cells = 0.5;
  // With a board: reject detections of ids not on it.
  bool reject_off_board = true;
  // Board recovery, fit tolerance and second-look decoding.
  RecoveryParams recovery;
  // Board acquisition (with an acquirer, set_acquirer): while the board is not followed (no
  // homography in the last frame) and fewer than acquire_min of its markers are detected,
  // the frame is searched again by the acquirer (a detector at relaxed thresholds); its
  // markers are taken (flagged recovered) only when at least acquire_min of the board's
  // markers, detected ones included, fit one homography of the board's layout within
  // acquire_tolerance of their mean side: the board guards the precision the relaxed
  // thresholds give up.
  int acquire_min = 3;
  double acquire_tolerance = 0.1;   // of the markers' mean side (a 6x6 marker's cell: 0.125)
  // Frames searched: one in acquire_every while the board is not followed (the cost bound:
  // a 1080p search at the relaxed thresholds with the second look took 12.6 ms thread CPU).
  int acquire_every = 3;
  // The default acquirer (set_default_acquirer): uwaruco at these settings.
  double acquire_threshold_constant = 2.0;
  double acquire_search_scale = 0.5;            // contours searched at this scale of the frame (uwaruco's 960 of 1080p)
  std::vector<int> acquire_windows{9, 39, 69};  // uwaruco's threshold_windows (1080p)
  bool acquire_retry = true;                    // the rejected candidates' second look
  // The default acquirer searches one tile of a acquire_tiles_x x acquire_tiles_y grid per
  // searched frame, in turn (the cost bound: a whole 1080p frame cost 12-25 ms); neighbouring
  // tiles overlap by acquire_overlap of the frame's side, so a board of which 3 markers fit
  // in that overlap lies within one tile. 1 x 1: the whole frame.
  int acquire_tiles_x = 1, acquire_tiles_y = 1;
  double acquire_overlap = 0.1;
  double acquire_noise_threshold = 0;  // uwaruco's fixed noise mask (max - min of a block's neighbourhood)
  int acquire_blur = 0;                // uwaruco's search_blur
};

struct TrackerStats {
  int detected = 0;     // detections accepted this frame
  int rejected = 0;     // detections rejected this frame
  int recovered = 0;    // board markers decoded at their predicted places (not detected)
  int redetected = 0;   // tracked markers decoded again at their predicted places
  int flowed = 0;       // carried by optical flow (kMarkerTracked)
  int predicted = 0;    // tracks alive but not seen: only their predicted quads
  int snapped = 0;      // detections moved onto their border edges
  int corrected = 0;    // detections whose edges did not fit, moved onto the edges at their predicted place
  int acquired = 0;     // board markers taken from the acquirer's search (also in recovered)
  bool searched = false;  // the acquirer searched this frame
  cv::Rect searched_rect;  // where (the tile; the whole frame for a set_acquirer detector)
};

class MarkerTracker {
 public:
  // book may be null (no decoding: no recovery, no re-detection); board may be empty.
  MarkerTracker(const TrackerParams &params, std::shared_ptr<const Codebook> book,
                std::optional<pose::Board> board);
  void reset();

  // One frame. markers: this frame's detections in; out: the accepted ones, then those
  // recovered, re-detected and followed (flagged). rejected: the detector's undecoded
  // candidates (may be empty). *predicted (when given) receives the predicted quads of
  // tracks alive but not found in this frame.
  void update(const cv::Mat &gray, const std::vector<Quad> &rejected, Markers &markers,
              std::vector<Quad> *predicted = nullptr);
  // The same on a frame's luma converted on demand (a packed RGB frame): only the regions
  // around the markers, their predictions and the patches are converted.
  void update(imgproc::LazyLuma &luma, const std::vector<Quad> &rejected, Markers &markers,
              std::vector<Quad> *predicted = nullptr);

  // The detector that searches a frame again while the board is not followed (see
  // TrackerParams::acquire_min); null: none. Needs a board.
  // Its rejected candidates get the detectors' second look (RejectedRetry), as in every
  // uwar detector element with retry-rejected.
  void set_acquirer(std::unique_ptr<MarkerDetector> acquirer);
  // The acquirer of TrackerParams::acquire_* for an ArUco dictionary (the board's): uwaruco
  // at relaxed thresholds on one tile a searched frame (made at the first frame's size).
  void set_default_acquirer(cv::Ptr<cv::aruco::Dictionary> dict);

  const TrackerStats &stats() const { return stats_; }
  const TrackerParams &params() const { return params_; }
  // The board's homography (board metres -> image) of the last frame, when known.
  bool board_homography(cv::Matx33d &h) const;

 private:
  struct Track {
    int id = -1;
    Quad corners{};
    std::array<cv::Point2f, 4> velocity{};  // per frame
    int age = 0;                 // frames since last decoded
    int hamming = 0;
    float confidence = 0;
    cv::Mat patch;               // grey around the marker in the last frame
    cv::Point patch_origin;
  };

  Track *find(int id);
  Quad predict(const Track &t) const;
  bool follow(imgproc::LazyLuma &luma, Track &t, const Quad &guess, Quad &out);
  void store_patch(imgproc::LazyLuma &luma, Track &t);
  // Where accepted_[i] is expected from the other detections' board homography, else from
  // its track's optical flow; false when neither says.
  bool expected_place(imgproc::LazyLuma &luma, size_t i, Quad &place);
  // Detections whose edges did not fit: corrected onto their edges at the expected place,
  // or rejected when far from it (TrackerParams::correct_unsnapped).
  void correct_unsnapped(imgproc::LazyLuma &luma);
  // Board acquisition (TrackerParams::acquire_min): appends the acquirer's board-consistent markers.
  void acquire(imgproc::LazyLuma &luma, Markers &markers);
  // Converts the luma around a quad (its bounding box, widened by a fifth of its side).
  void ensure_quad(imgproc::LazyLuma &luma, const Quad &q) const;

  TrackerParams params_;
  std::shared_ptr<const Codebook> book_;
  std::unique_ptr<QuadDecoder> decoder_;
  std::unique_ptr<BoardRecovery> board_;
  std::unique_ptr<MarkerDetector> acquirer_;
  std::unique_ptr<RejectedRetry> acquirer_retry_;
  Markers acquired_, fit_set_;
  int unfollowed_ = 0;  // frames in a row the acquisition has looked at
  int tile_ = 0;        // the next tile searched
  // The default acquirer's dictionary, made for the frame size it was made for (its tile).
  cv::Ptr<cv::aruco::Dictionary> default_dict_;
  cv::Size acquirer_frame_;
  cv::Rect tile_rect(cv::Size frame, int k) const;
  std::vector<Track> tracks_;
  TrackerStats stats_;
  bool have_h_ = false, have_prev_h_ = false;
  cv::Matx33d h_, prev_h_;
  // Scratch.
  std::vector<int> outliers_;
  std::vector<char> keep_, snapped_;
  Markers others_;
  std::vector<cv::Point2f> p0_, p1_, pb_;
  std::vector<uchar> status_, status_b_;
  std::vector<float> err_;
  Markers accepted_;
  std::vector<cv::Point2f> refine_;
  imgproc::LazyLuma plane_;
};

}  // namespace uwar::detect
