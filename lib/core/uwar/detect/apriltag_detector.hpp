// libapriltag 3 behind uwar's interface, on AprilTag's own families and on OpenCV's
// ArUco dictionaries turned into AprilTag families at run time.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "uwar/detect/detector.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/marker.hpp"

struct apriltag_family;
struct apriltag_detector;

namespace uwar::detect {

// libapriltag asserts (aborts the process) on a quad image (the frame after quad-decimate)
// with a side of this many pixels or more; AprilTagDetector::detect throws uwar::Error then.
constexpr int kMaxAprilTagQuadSide = 32768;

// libapriltag's detector settings; the defaults are libapriltag's own.
struct AprilTagParams {
  // Quads are searched on the image shrunk by this factor (1: full resolution). Faster,
  // shorter range; with refine_edges the corners are still fitted on the full image.
  float quad_decimate = 2.0f;
  // Gaussian blur (sigma, pixels) of the image quads are searched on; negative sharpens.
  float quad_sigma = 0.0f;
  // Worker threads of libapriltag's pool.
  int threads = 1;
  // Snap the quad edges to the strongest gradients of the full-resolution image.
  bool refine_edges = true;
  // Sharpening of the sampled bit values before decoding (helps small, blurry tags).
  double decode_sharpening = 0.25;
  // Most bits corrected when decoding (0..3). Capped per family: at the dictionary's
  // maxCorrectionBits for ArUco ones, and so that the decode table stays small
  // (kMaxDecodeTableEntries); AprilTagFamily::hamming_limit says the cap.
  int max_hamming = 2;
};

// libapriltag's quick-decode table holds every code with every error pattern up to the
// hamming limit (x3 for open addressing, 16 bytes an entry): beyond this many entries
// (256 MiB, seconds to build) the limit is lowered. tagStandard52h13, tagCircle49h12 and
// tagCustom48h12 therefore correct at most 1 bit (at 2 they would need 4.5-7 GiB).
constexpr long long kMaxDecodeTableEntries = 1LL << 24;

// One apriltag_family_t, owned: either a native libapriltag family or one built from an
// ArUco dictionary (our own codes and bit arrays).
// Markers in a native libapriltag family (tag36h11: 587, tag25h9: 35, ...); -1 for another name.
int native_family_size(const std::string &name);

class AprilTagFamily {
 public:
  ~AprilTagFamily();
  AprilTagFamily(const AprilTagFamily &) = delete;
  AprilTagFamily &operator=(const AprilTagFamily &) = delete;

  // tag36h11, tag25h9, tag16h5, tagStandard41h12, tagStandard52h13, tagCircle21h7,
  // tagCircle49h12, tagCustom48h12.
  static const std::vector<std::string> &native_names();
  static bool is_native_name(const std::string &name);
  static std::unique_ptr<AprilTagFamily> native(const std::string &name);

  // An ArUco dictionary as an AprilTag family: n x n data cells inside a 1-cell black
  // border (width_at_border n+2) and a white quiet zone (total_width n+4). The bits are
  // laid out in libapriltag's quadrant order, so that its rotate90 (a cyclic shift by
  // nbits/4, the centre cell last for odd n) is a quarter turn of the marker, and ids
  // and corners come out as ArUco's. Throws uwar::Error for markers above 7x7 (more than
  // 63 bits) or dictionaries above 65535 markers.
  static std::unique_ptr<AprilTagFamily> from_aruco(const cv::aruco::Dictionary &dict,
                                                    const std::string &name);

  // The family a detector's settings name: a dictionary file (OpenCV's format), else a
  // native family name, else a predefined ArUco dictionary name. *family receives the
  // name markers are reported under. Throws uwar::Error naming the bad name or file.
  static std::unique_ptr<AprilTagFamily> resolve(const std::string &name, const std::string &file,
                                                 std::string *family);

  // Bit arrangement helpers (exposed for tests): the data cells (x, y in 1..n) of an
  // n x n marker in libapriltag's quadrant order.
  static std::vector<cv::Point> quadrant_order(int n);

  apriltag_family *get() const { return family_; }
  const std::string &name() const { return name_; }
  // Most bits this family may correct: min(3, safe correction, decode-table budget).
  int hamming_limit() const { return hamming_limit_; }

 private:
  AprilTagFamily() = default;
  apriltag_family *family_ = nullptr;
  void (*destroy_)(apriltag_family *) = nullptr;  // native families: libapriltag's destroy
  std::string name_;
  int hamming_limit_ = 0;
};

class AprilTagDetector final : public MarkerDetector {
 public:
  AprilTagDetector(std::unique_ptr<AprilTagFamily> family, const AprilTagParams &params);
  ~AprilTagDetector() override;
  AprilTagDetector(const AprilTagDetector &) = delete;
  AprilTagDetector &operator=(const AprilTagDetector &) = delete;

  // Corners in ArUco order (TL, TR, BR, BL = AprilTag p[3], p[2], p[1], p[0]), pixel
  // centres at integer coordinates as everywhere in uwar; hamming = bits corrected,
  // confidence = libapriltag's decision margin.
  void detect(const cv::Mat &gray, Markers &out) override;

  // Takes new quad-decimate, quad-sigma, refine-edges and decode-sharpening for the next
  // detect, in place: no new decode table, no new libapriltag detector and worker pool.
  // A rebuild per change made a new pool per change, and libapriltag 3.3's new pools can
  // crash in their first runs (issue 20: a segfault within seconds of quad-sigma set every
  // 1 ms at 4 threads; toggling threads 2 of 3 runs). `threads` is not taken here: a new
  // thread count needs a new pool, so it applies when the detector is next built (start).
  void update(const AprilTagParams &params);

  // rejected() stays empty: libapriltag 3's apriltag_detector_detect frees its quads inside
  // and returns only decoded tags. (apriltag_quad_thresh is exported but undeclared; calling
  // it would repeat the quad search, the main cost.) Board-aware recovery therefore samples
  // the predicted quads of an AprilTag board directly.

  const AprilTagFamily &family() const { return *family_; }
  int hamming() const { return hamming_; }  // bits corrected at most, after the caps

 private:
  std::unique_ptr<AprilTagFamily> family_;
  apriltag_detector *td_ = nullptr;
  int hamming_ = 0;
  cv::Mat blur_scratch_;  // a frame copy, only when libapriltag would blur it in place
};

}  // namespace uwar::detect
