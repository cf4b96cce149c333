// Matching detections to ground truth in one frame, the rules uwcountsink and
// uwbench score with. GStreamer-free: plain quads in, counts out.
//
// A detection matches a truth marker when family (canonical_family) and id are equal and the mean
// distance of their four corresponding corners (corner_shift) is at most max_mean_distance. Each
// truth marker takes at most one detection (the closest); every other detection is a
// false positive, every unmatched truth marker a miss. So a wrong id is one FP and one
// miss, a marker found twice is one TP and one FP.
#pragma once

#include <cstddef>
#include <string_view>
#include <vector>

namespace uwar::score {

struct Quad {
  std::string_view family;  // must outlive the match (GQuark strings do)
  int id = 0;
  float corners[8] = {};    // x0,y0 .. x3,y3, TL TR BR BL
};

// The family name matching compares: one name per set of codes and ids. OpenCV's
// DICT_APRILTAG_16h5, _25h9 and _36h11 are libapriltag's tag16h5, tag25h9 and tag36h11: the
// same codes under the same ids, but OpenCV (4.6) reads a marker turned by half a turn: its
// first corner (top-left) is the printed bottom-right, libapriltag's is the printed top-left
// (checked on AprilRobotics' canonical bitmaps and on rendered frames,
// tests/python/test_contract.py). Every other name (DICT_APRILTAG_36h10 too, which libapriltag
// does not ship) is itself. Reports keep the names as the detector and the truth gave them.
std::string_view canonical_family(std::string_view family);
// How a detection's corners correspond to a truth marker's: detection corner k is truth corner
// (k + shift) % 4. 0 for the same name, 2 between an OpenCV and a libapriltag name of one
// family (the half turn above), -1 for different families.
int corner_shift(std::string_view detection_family, std::string_view truth_family);

// Mean Euclidean distance of the four corresponding corners (b's corner k is a's (k + shift) % 4).
double mean_corner_distance(const Quad &a, const Quad &b, int shift = 0);
// Side of the square with the quad's area (shoelace), in pixels: the marker's size.
double quad_size_px(const Quad &q);

struct FrameMatch {
  std::vector<int> truth_to_detection;  // index of the matched detection, or -1
  std::vector<int> detection_to_truth;  // index of the matched truth marker, or -1
  std::vector<double> truth_error;      // mean corner distance of the match, or -1
  std::size_t tp = 0, fp = 0, misses = 0;
  double squared_corner_error = 0;      // sum over every corner of every match
  std::size_t n_corners = 0;            // corners summed in squared_corner_error
};

// Fills `out` (its vectors are reused: no allocation once they have grown).
// Throws std::invalid_argument for a negative max_mean_distance.
void match_frame(const std::vector<Quad> &truth, const std::vector<Quad> &detections,
                 double max_mean_distance, FrameMatch &out);

// Sums over frames.
struct ScoreTotals {
  std::size_t frames = 0, tp = 0, fp = 0, misses = 0;
  double squared_corner_error = 0;
  std::size_t n_corners = 0;

  void add(const FrameMatch &m);
  double recall() const;      // tp / (tp + misses); 0 when there is no truth marker
  double precision() const;   // tp / (tp + fp); 0 when nothing was detected
  double corner_rmse() const; // RMS corner distance of the matches; 0 without matches
};

}  // namespace uwar::score
