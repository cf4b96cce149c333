// Decoding one given quad, for every detector: the second look of board-aware recovery
// and of tracking (a predicted quad, or a candidate the detector rejected). The quad's
// cells are sampled through its homography, split by Otsu's threshold on the quad
// (optionally after removing a linear illumination gradient across it), and matched in
// every rotation against a codebook: an OpenCV ArUco dictionary or a libapriltag family.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/marker.hpp"

struct apriltag_family;

namespace uwar::detect {

// A marker family's codes and bit layout, in one form for ArUco dictionaries and AprilTag
// families. The marker's grid is `grid` x `grid` cells between the quad's corners (the
// outer edge of the black border); bit i lies in cell cells[i] (which may lie outside the
// grid, as in tagStandard41h12); the ring of cells on the grid's edge is the border.
class Codebook {
 public:
  // ArUco: n x n data cells inside a one-cell border (grid n + 2), bits row-major from the
  // top-left as Dictionary::getBitsFromByteList gives them; correction = maxCorrectionBits.
  static std::shared_ptr<const Codebook> from_aruco(const cv::aruco::Dictionary &dict,
                                                    const std::string &name);
  // A libapriltag family (bit_x/bit_y cells in a width_at_border grid, codes MSB first,
  // white = 1); correction = (h - 1) / 2, at most 3.
  static std::shared_ptr<const Codebook> from_apriltag(const apriltag_family &family);
  // The family a detector's settings name: a dictionary file, else a native AprilTag family,
  // else a predefined ArUco dictionary. Throws uwar::Error naming a bad name or file.
  static std::shared_ptr<const Codebook> resolve(const std::string &name, const std::string &file);

  const std::string &name() const { return name_; }
  int grid() const { return grid_; }
  int nbits() const { return (int) cells_.size(); }
  int size() const { return (int) codes_.size() / 4; }  // number of ids
  int correction() const { return correction_; }       // bits the family corrects safely
  bool reversed_border() const { return reversed_border_; }
  const std::vector<cv::Point> &cells() const { return cells_; }
  // codes_[4 * id + r]: the bits read (bit i at position i, LSB first) from a quad whose
  // corner order is turned r quarter turns from the marker's own TL, TR, BR, BL.
  uint64_t code(int id, int rotation) const { return codes_[4 * (size_t) id + rotation]; }

 private:
  Codebook() = default;
  void finish(const std::vector<uint64_t> &upright);  // builds the rotated codes

  std::string name_;
  int grid_ = 0;
  int correction_ = 0;
  bool reversed_border_ = false;
  std::vector<cv::Point> cells_;
  std::vector<uint64_t> codes_;
};

struct QuadDecodeParams {
  // Most bits corrected: max_hamming when >= 0, else correction_rate x the codebook's
  // correction() (ArUco's errorCorrectionRate, 0.6 by default). An unknown-id decode also
  // needs the best match to be unique (no other id or rotation as close).
  int max_hamming = -1;
  double correction_rate = 0.6;
  // Samples per cell side (s x s bilinear samples in the middle of each cell).
  int samples_per_cell = 3;
  // Fraction of a cell's side left out at each edge of it (blur between cells).
  double cell_margin = 0.2;
  // The quad's samples must spread at least this much (grey levels, standard deviation).
  double min_stddev = 5.0;
  // Fraction of the border ring's cells allowed to read white.
  double max_border_error_rate = 0.2;
  // Remove a linear illumination gradient across the quad before thresholding (turbid
  // water lit from above; a quad half in a caustic).
  bool normalize = false;
  // Instead (when set, normalize is ignored): a multiplicative light falloff, quadratic in
  // the log of the grey level across the quad, divided out (a diver's torch: a spot whose
  // light falls off over a marker by more than a linear gradient models; reflectance times
  // light, so the black and white cells scale together). The values keep the quad's mean
  // brightness.
  bool shading = false;
  // Smallest decision margin accepted (grey levels).
  double min_margin = 0.0;
  // ... and as a fraction of the distance between the white and the black cells' means
  // (0.5 at most: every cell at its class's mean), which no stretch of the grey levels moves.
  double min_relative_margin = 0.0;
};

// Thresholds for a second look at a quad whose id is already expected (a predicted or
// tracked quad): more bits corrected and a fainter quad accepted, since the id and its
// rotation are checked against the expectation.
QuadDecodeParams relaxed_decode_params();

class QuadDecoder {
 public:
  QuadDecoder() = default;
  QuadDecoder(std::shared_ptr<const Codebook> book, const QuadDecodeParams &params);

  // Any id, any rotation. quad: four image points in clockwise order (any starting corner).
  // On success fills out (id, corners in ArUco order, hamming, confidence = decision
  // margin; flags untouched) and returns true.
  bool decode(const cv::Mat &gray, const Quad &quad, Marker &out);
  // Only `id`; with keep_rotation the quad is taken to be in ArUco order already (a
  // prediction) and only rotation 0 is accepted.
  bool decode_id(const cv::Mat &gray, const Quad &quad, int id, bool keep_rotation, Marker &out);

  // decode() of `quad` on the samples the last read of `from` took of it (the same codebook,
  // samples_per_cell and cell_margin; from must keep_samples): a second model of the light
  // without sampling the quad again, with the result a fresh decode() would give. False when
  // from's last read was of another quad or did not sample it.
  bool decode_from(const QuadDecoder &from, const Quad &quad, Marker &out);
  // Keep each read's samples for decode_from (a copy of a few hundred floats per read).
  void keep_samples(bool on) { keep_samples_ = on; }

  const QuadDecodeParams &params() const { return params_; }
  void set_params(const QuadDecodeParams &p) { params_ = p; }
  const std::shared_ptr<const Codebook> &codebook() const { return book_; }

 private:
  // Samples, thresholds and packs the bits of the quad as given (rotation 0 = quad order).
  bool read(const cv::Mat &gray, const Quad &quad, uint64_t &bits, float &margin);
  // read()'s two steps: the quad's cells sampled (values_, cell_mean_; false when a corner is
  // not finite or the quad lies mostly outside the image), then the light model, the split
  // and the border check on them.
  bool sample(const cv::Mat &gray, const Quad &quad);
  bool classify(uint64_t &bits, float &margin);
  // The codebook's best id for the bits read (unique, within max_hamming).
  bool match(uint64_t bits, float margin, const Quad &quad, Marker &out) const;
  int max_hamming() const;

  std::shared_ptr<const Codebook> book_;
  QuadDecodeParams params_;
  // Scratch, reused.
  std::vector<cv::Point2f> grid_pts_;  // sample points in cell units
  std::vector<int> owner_;             // sample -> cell slot
  std::vector<float> values_, cell_mean_;
  std::vector<char> white_;
  std::vector<cv::Point> slot_cells_;  // slot -> cell
  std::vector<int> slot_bit_;          // slot -> bit index, -1 for border
  bool keep_samples_ = false, raw_valid_ = false;
  std::vector<float> raw_values_, raw_cell_mean_;  // the last read's samples (keep_samples)
  Quad raw_quad_{};
};

// The detectors' second look at the candidates they rejected, on a locally normalised patch.
// The decode step is where low-contrast markers are lost: a candidate's outline was found
// (an adaptive threshold follows the local mean), but its cells spread less than the decoder's
// absolute threshold (ArUco's minOtsuStdDev, 5 grey levels) and it is rejected. Here each
// rejected quad's region (its bounding box grown by `margin` x its size) is stretched by the
// region's own histogram (the black-th and white-th percentiles to 0 and 255, as MBUWWB does
// for found markers) into a scratch patch and decoded there (QuadDecoder, any id, the usual
// thresholds on the stretched values, with a linear illumination gradient across the quad
// removed: a marker at a caustic's or a torch's edge, whose outline the adaptive threshold
// finds but which one Otsu split over the quad cannot read). A region whose percentiles span less than `min_range`
// grey levels is left alone (noise, not a pattern). No allocation once the scratch has grown.
struct RejectedRetryParams {
  double margin = 0.15;
  double black = 1.0, white = 99.0;
  double min_range = 4.0;
  int max_quads = 64;  // retried per frame at most (the cost bound), in the order given
  // A decoded quad's corners are the contour's (a rejected candidate is never refined by the
  // detector; uwaruco's come from its half-size search): snap them to the patch with
  // cv::cornerSubPix, half-window refine_window_rate of a cell (at least 2 px), kept only when
  // the marker still decodes on them as the same id, no worse (refine_decoded_corners).
  bool refine = true;
  double refine_window_rate = 0.4;
  QuadDecodeParams decode = default_decode();
  // A quad the decode above leaves undecoded is read once more with the torch's shading
  // model (QuadDecodeParams::shading) instead of the linear gradient, with shading_decode's
  // margins: the patch's stretch comes from the region's brightest pixels, which in a torch's
  // spot are far brighter than the marker's dim side, so an absolute margin on the patch
  // rejects a marker whose cells read cleanly; the margin relative to the cells' own
  // separation does not depend on the stretch.
  bool shading_fallback = true;
  double shading_min_margin = 8.0;
  double shading_min_relative_margin = 0.3;
  static QuadDecodeParams default_decode() {
    QuadDecodeParams p;
    p.normalize = true;   // and a linear illumination gradient removed (a caustic's edge)
    p.min_margin = 24.0;  // on the stretched patch's 0..255
    return p;
  }
};

class RejectedRetry {
 public:
  RejectedRetry(std::shared_ptr<const Codebook> book, const RejectedRetryParams &params = {});

  // Retries every quad of `rejected` (any corner order, either winding) whose centre is not
  // on a marker of `markers`; a decoded one is appended to `markers` (flagged
  // kMarkerRecovered, corners in ArUco order, confidence = the margin on the patch scaled
  // back to the frame's grey levels). still_rejected (optional) gets the quads that stayed
  // undecoded. Returns the number of markers added.
  int retry(const cv::Mat &gray, const std::vector<Quad> &rejected, Markers &markers,
            std::vector<Quad> *still_rejected = nullptr);

  const RejectedRetryParams &params() const { return params_; }

 private:
  RejectedRetryParams params_;
  QuadDecoder decoder_, shaded_;
  cv::Mat patch_;  // scratch, grown to the largest region seen
  std::vector<cv::Point2f> refine_;
};

}  // namespace uwar::detect
