// uwauto's algorithm (GStreamer-free): an online choice of the luma enhancement steered by what
// the detector downstream found, and the local contrast stretch of the regions around the
// candidates it rejected. See docs/uwauto.md.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "uwar/imgproc/clahe.hpp"
#include "uwar/enhance/white_balance.hpp"
#include "uwar/imgproc/gaussian_blur.hpp"
#include "uwar/imgproc/gray.hpp"

namespace uwar::enhance {

// The real-time enhancements uwauto chooses among (all on the luma, in place).
enum AutoArm : int {
  kAutoNone = 0,   // the frame as it is
  kAutoClahe2,     // CLAHE clip limit 2, 8x8 tiles (uwclahe's default)
  kAutoClahe4,     // CLAHE clip limit 4
  kAutoDeblur1,    // unsharp mask sigma 2.8, weight 1
  kAutoDeblur4,    // unsharp mask sigma 2.8, weight 4
  kAutoStretch,    // percentile stretch 2/98 of the luma histogram (WB on the grey level)
  kAutoMarkerStretch,  // the same over the markers found in the previous frame (MBUWWB on Y)
  kAutoWb,         // colour: uwwb 3/97, each of R, G, B stretched by its own histogram
  kAutoMbwb,       // colour: uwmbwb 3/97, margin 0.1, over the markers of the last report
  kAutoArmCount
};

// "none", "clahe2", "clahe4", "deblur1", "deblur4", "stretch", "mbstretch", "wb", "mbwb".
const char *auto_arm_name(int arm);
// The arm of that name, or -1.
int auto_arm_from_name(const std::string &name);
// Every arm's bit.
constexpr unsigned kAutoAllArms = (1u << kAutoArmCount) - 1;
// uwauto's default arms: none, clahe2, clahe4, deblur1, deblur4, wb, mbwb (the real-time
// enhancers; the luma stretches are the WB arms' grey-level stand-ins, chosen only by name).
constexpr unsigned kAutoDefaultArms = kAutoAllArms & ~((1u << kAutoStretch) | (1u << kAutoMarkerStretch));
// Whether the arm works on the colour image (R, G, B) rather than on the luma.
constexpr bool auto_arm_is_color(int arm) { return arm == kAutoWb || arm == kAutoMbwb; }
// The colour arms' settings: the fixed elements' (uwwb black/white-percentile=3/97, uwmbwb's
// defaults), so that an arm is that element's output, byte for byte.
constexpr double kAutoWbBlack = 3.0, kAutoWbWhite = 97.0, kAutoMbwbMargin = 0.1;

// Applies one arm in place on an 8-bit plane. The scratch is kept across frames (no per-frame
// allocation once the size is known). marker_quads: 8 floats per marker in a from_w x from_h
// frame (for kAutoMarkerStretch; with none it falls back to the whole frame).
class AutoEnhancer {
 public:
  void apply(cv::Mat &y, int arm, const std::vector<float> &marker_quads, int from_w, int from_h);
  // A colour arm (auto_arm_is_color) in place on a packed 8-bit RGB image (3 or 4 channels,
  // `layout` says where R, G, B sit): kAutoWb is uwwb's white_balance at 3/97, kAutoMbwb
  // uwmbwb's marker_stretch over marker_quads (margin 0.1) with the whole frame's histograms
  // when no marker is known (uwmbwb's fallback=whole-image).
  void apply_color(cv::Mat &packed, const imgproc::PackedLayout &layout, int arm,
                   const std::vector<float> &marker_quads, int from_w, int from_h);
  // A protected probe: `arm` everywhere except around the markers of marker_quads (each one's
  // bounding box grown by `grow` x its size), where the frame gets `keep` (the incumbent, which
  // found them), so that trying another enhancement cannot lose the markers already found.
  // Both are computed on the whole frame (CLAHE's tiles, the blur's reach) and the boxes copied
  // over: the cost of two arms. Returns the number of boxes kept (0: `arm` on the whole frame).
  int apply_protected(cv::Mat &y, int arm, int keep, const std::vector<float> &marker_quads, int from_w,
                      int from_h, double grow);

 private:
  imgproc::Clahe clahe_;
  imgproc::GaussianBlur blur_;
  cv::Mat blurred_, mask_, kept_;
  std::vector<cv::Rect> boxes_;
  std::array<uint32_t, 256> hist_{};
  std::array<uint8_t, 256> lut_{};
  RgbHistograms rgb_hist_;
  cv::Mat rgb_lut_, rgb_mask_;
};

// Stretches, in place, the luma of the region around each quad (8 floats each, in a
// from_w x from_h frame, scaled to y's size): the quad's bounding box grown by margin x its size,
// mapped by its own histogram's black-th and white-th percentiles to 0..255. At most
// max_regions regions and max_area_fraction of the frame in all are touched (the largest
// quads first are not preferred: the quads are taken in the order given), so the cost is
// bounded. Returns the number of regions stretched.
int stretch_regions(cv::Mat &y, const std::vector<float> &quads, int from_w, int from_h,
                    double margin, double black, double white, int max_regions,
                    double max_area_fraction);

// The number of markers a detector report counts for: a marker whose id was also reported in
// one of the previous `window` frames counts 1, a marker seen for the first time `fresh`
// (false detections are mostly one-frame ids). Fixed memory: ids are hashed into 4096 slots.
class MarkerTrust {
 public:
  explicit MarkerTrust(int window = 12, double fresh = 0.5) : window_(window), fresh_(fresh) {}
  double score(uint64_t frame, const int *ids, int n);
  void reset() { last_.fill(kNever); }

 private:
  static constexpr uint64_t kNever = ~uint64_t(0);
  int window_;
  double fresh_;
  std::array<uint64_t, 4096> last_ = init();
  static std::array<uint64_t, 4096> init() {
    std::array<uint64_t, 4096> a;
    a.fill(kNever);
    return a;
  }
};

// The online choice. One arm is the incumbent and enhances most frames; a small share of frames
// probes another arm. A probe's reward is compared with the incumbent's on the nearest frames
// before and after it (the scene barely moves between neighbouring frames, so this paired
// difference cancels what the camera sees), and each arm keeps a discounted mean of those
// differences: an arm whose mean exceeds the switch margin after enough probes becomes the
// incumbent (scores re-based on it). Which arm probes next: the highest optimistic score (mean
// + exploration bonus that grows with the frames since its last probe), so hopeless arms are
// probed rarely and promising ones often. Feedback may arrive late and in any order; it is
// matched by frame number (a ring of the last 128 frames). No allocation after construction.
class AutoChooser {
 public:
  struct Config {
    unsigned arms = kAutoDefaultArms;  // bits of the arms allowed
    int initial = kAutoNone;       // incumbent at the start (must be allowed)
    double probe_share = 0.05;     // share of frames that probe another arm
    double warmup_share = 0.4;     // the share while the incumbent finds nothing (probing
                                   // costs nothing then) or lost much of its usual reward
    double early_share = 0.15;     // the share during the first warmup frames otherwise
    int warmup = 90;
    double decay = 0.866;          // weight of an arm's older differences per new compared
                                   // frame (0.75 per two, as with the 3-frame probe blocks)
    double margin = 0.3;           // switch when an arm's mean difference exceeds
                                   // max(margin x min(1, max(the incumbent's mean reward,
                                   // sparse)), margin_rel x the incumbent's mean reward)
    double margin_rel = 0.03;
    double sparse = 0.2;           // below one marker a frame the margin and the least spread
                                   // of a difference shrink with the reward, down to this share:
                                   // a gain of 0.25 markers a frame over an incumbent that finds
                                   // none is all there is to gain (env4 with aruco3)
    double min_weight = 2.5;       // discounted count of compared probe frames an arm needs
                                   // before it can win (3 of 1-frame probes: 1.5 let two
                                   // lucky ones switch between equal sparse arms)
    double confidence = 2.0;       // and its mean must exceed this many standard errors
    // A probe is this many consecutive frames of one arm, of which the first `settle` are not
    // compared (nor the first one back): for detectors that carry state from frame to frame.
    // One frame, compared (session 10): each probe frame is paired with the incumbent's frames
    // just before and after it, and three times as many probes fit in the same share (replayed
    // on the grid's fixed runs: mean auto / best fixed 0.968 -> 0.989; 3-frame blocks with
    // the first not compared left a 10-s clip 15-25 compared probes, too few to confirm a gain
    // of 7 % or to take one that lasts 90 frames).
    int probe_frames = 1;
    int settle = 0;
    int neighbour_span = 8;        // frames searched on each side for the incumbent's reward
    // A probe whose frames and compared frames all found nothing says nothing about the arms
    // (nothing is in view): it is not counted, so the arms are still untried when the markers
    // appear (env2's approach: every arm scored 0 for 200 frames, then the zeros outweighed
    // the first real gains).
    bool skip_empty = true;
    // Which arm probes: the highest mean difference + ucb standard errors of it (+ the bonus
    // for the frames since its last probe). 0: the older bonus of 0.15 x the incumbent's
    // reward / sqrt(probes), far below a probe's noise: one unlucky probe block made an arm
    // look hopeless for hundreds of frames.
    double ucb = 1.0;
    // An arm whose mean difference is above promising_se standard errors (but not yet enough
    // to switch) is probed at promising_share: probing it costs nothing in expectation, and a
    // 10-s clip at probe_share leaves too few probes to confirm even a large gain (env2: CLAHE
    // 4 +20 % over CLAHE 2, probed once in 60 frames). 0.2, not 0.3: at 0.3 the arms that look
    // promising by chance cost more where the arms are alike (replayed, docs/uwauto.md).
    double promising_share = 0.2;
    double promising_se = 1.0;
    double alarm_keep = 0.25;      // weight of the arms' evidence kept when the incumbent's
    double alarm_drop = 0.55;      // reward falls below this share of its long mean
    double forget_frames = 1000;   // an arm that lost by the incumbent's mean reward is tried
                                   // again after about this many frames (less when it lost less)
  };

  AutoChooser() { reset(); }
  explicit AutoChooser(const Config &c) : cfg_(c) { reset(); }
  void configure(const Config &c) {
    cfg_ = c;
    reset();
  }
  void reset();

  // The arm for frame `frame` (called once per frame, frames increasing).
  int choose(uint64_t frame);
  // The detector's reward for frame `frame` (any order; unknown or too old frames are ignored).
  void feedback(uint64_t frame, double reward);

  int incumbent() const { return incumbent_; }
  // Whether `frame` (one of the last 128) was enhanced by the incumbent of its time, neither a
  // probe nor unknown: its markers are the incumbent's.
  bool by_incumbent(uint64_t frame) const {
    const Slot &s = ring_[frame % kRing];
    return s.frame == frame && !s.probe && s.arm == s.base;
  }
  // Discounted mean difference of arm against the incumbent (0 for the incumbent).
  double score(int arm) const { return arm == incumbent_ ? 0.0 : num_[arm] / std::max(den_[arm], 1e-9); }
  double weight(int arm) const { return den_[arm]; }
  uint64_t switches() const { return switches_; }

 private:
  struct Slot {
    uint64_t frame = ~uint64_t(0);
    int arm = -1, base = -1;  // arm used; incumbent at that time
    bool probe = false, skip = false, has_reward = false, evaluated = false;
    double reward = 0;
  };
  static constexpr int kRing = 128;
  Slot &slot(uint64_t f) { return ring_[f % kRing]; }
  void evaluate(uint64_t latest);
  bool evaluate_probe(Slot &p, bool final);
  int next_probe_arm(uint64_t frame, double *priority) const;
  bool promising() const;
  void maybe_switch();
  double stderr_of(int arm) const;
  // 1 from one marker a frame up, the incumbent's mean reward below, at least cfg_.sparse.
  double sparse_scale() const { return std::clamp(base_mean_, std::min(cfg_.sparse, 1.0), 1.0); }

  Config cfg_;
  std::array<Slot, kRing> ring_;
  std::array<double, kAutoArmCount> num_{}, den_{}, sq_{};
  std::array<uint64_t, kAutoArmCount> last_probe_{};
  std::array<int, kAutoArmCount> empty_{};  // probes since the last counted one that saw nothing
  int incumbent_ = kAutoNone;
  double credit_ = 0, base_mean_ = 0, fast_mean_ = 0, long_mean_ = 0;
  int block_arm_ = -1, block_left_ = 0, settle_left_ = 0;
  uint64_t last_probe_frame_ = 0, switches_ = 0, incumbent_frames_ = 0;
  bool any_probe_ = false, alarm_ = false;
};

}  // namespace uwar::enhance
