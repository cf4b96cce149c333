// uwar::UwArucoDetector on cv::Mat (lib level): hazy versions of the real OpenCV photos
// against uwar::ArucoDetector, the frame-to-frame feedback, determinism, large frames,
// bad parameters; and the uwaruco element's own errors.
#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/error.hpp"
#include "uwar/imgproc/box_filter.hpp"
#include "uwar/imgproc/resize.hpp"
#include "uwar/detect/aruco_detector.hpp"
#include "uwar/imgproc/contours.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/marker_bits.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/detect/quad_decoder.hpp"
#include "uwar/detect/uwaruco_detector.hpp"

namespace {

struct Truth {
  int id;
  cv::Point2f corners[4];
};

std::vector<Truth> ground_truth(const std::string &image) {
  cv::FileStorage fs(uwtest::data_path("markers/opencv/ground_truth.json"), cv::FileStorage::READ);
  std::vector<Truth> out;
  for (const auto &m : fs[image]["markers"]) {
    Truth t;
    t.id = (int) m["id"];
    int k = 0;
    for (const auto &c : m["corners"]) t.corners[k++] = {(float) (double) c[0], (float) (double) c[1]};
    out.push_back(t);
  }
  return out;
}

struct Photo {
  const char *file;
  const char *dictionary;
  const char *dictionary_file;  // relative to the data folder, or ""
};
const Photo kPhotos[] = {{"singlemarkersoriginal.jpg", "DICT_6X6_250", ""},
                         {"gboriginal.jpg", "", "markers/opencv/tutorial_dict.yml"},
                         {"choriginal.jpg", "DICT_6X6_250", ""}};

cv::Ptr<cv::aruco::Dictionary> dictionary_of(const Photo &p) {
  std::string family;
  return uwar::detect::resolve_aruco_dictionary(
      p.dictionary, *p.dictionary_file ? uwtest::data_path(p.dictionary_file) : "", &family);
}

// Under water in a few strokes: contrast cut around the mean, a blue-green cast (red
// absorbed, a veil of scattered light added), blur, sensor noise; seeded, so repeatable.
cv::Mat hazy(const cv::Mat &bgr, double contrast, double blur_sigma, double noise_sigma, int seed) {
  cv::Mat f;
  bgr.convertTo(f, CV_32FC3, 1.0 / 255);
  const cv::Scalar mean = cv::mean(f);
  f = (f - mean) * contrast + mean;
  std::vector<cv::Mat> ch;
  cv::split(f, ch);
  ch[0] = ch[0] * 0.9 + 0.35;  // B
  ch[1] = ch[1] * 0.8 + 0.25;  // G
  ch[2] = ch[2] * 0.35 + 0.05; // R
  cv::merge(ch, f);
  if (blur_sigma > 0) cv::GaussianBlur(f, f, cv::Size(), blur_sigma);
  cv::Mat noise(f.size(), f.type());
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0, noise_sigma / 255.0);
  f += noise;
  cv::Mat out, gray;
  f.convertTo(out, CV_8UC3, 255);
  cv::cvtColor(out, gray, cv::COLOR_BGR2GRAY);
  return gray;
}

double max_axis_error(const uwar::Marker &m, const Truth &t, float scale = 1.f) {
  double e = 0;
  for (int k = 0; k < 4; ++k) {
    // Pixel centres of the photo mapped into an image `scale` times larger.
    const cv::Point2f g = (t.corners[k] + cv::Point2f(0.5f, 0.5f)) * scale - cv::Point2f(0.5f, 0.5f);
    e = std::max({e, (double) std::fabs(m.corners[k].x - g.x), (double) std::fabs(m.corners[k].y - g.y)});
  }
  return e;
}

// The truth ids among `found` whose corners are within tol; fails on anything else.
std::set<int> matched_ids(const uwar::Markers &found, const std::vector<Truth> &truth, double tol,
                          const std::string &what, float scale = 1.f) {
  std::map<int, const Truth *> by_id;
  for (const auto &t : truth) by_id[t.id] = &t;
  std::set<int> ids;
  for (const auto &m : found) {
    auto it = by_id.find(m.id);
    if (it == by_id.end()) {
      ADD_FAILURE() << what << ": false marker id " << m.id;
      continue;
    }
    const double e = max_axis_error(m, *it->second, scale);
    EXPECT_LE(e, tol) << what << ": id " << m.id << " corners off by " << e << " px";
    EXPECT_TRUE(ids.insert(m.id).second) << what << ": id " << m.id << " reported twice";
  }
  return ids;
}

}  // namespace

// (a) The hazy photos: uwaruco finds every marker ArUco finds, clearly more in all, and
// nothing false. Corners may move by blur, hence 2 px here (the 1 px check on the clean
// photos is in test_detectors).
TEST(UwArucoLib, HazyPhotosMoreThanAruco) {
  UW_REQUIRE_DATA();
  struct Severity { double contrast, blur, noise; };
  const Severity severities[] = {{0.2, 1.0, 2.0}, {0.15, 0.8, 1.5}, {0.15, 1.0, 2.0}};
  int truth_total = 0, aruco_total = 0, uw_total = 0;
  for (const Photo &p : kPhotos) {
    auto dict = dictionary_of(p);
    const auto truth = ground_truth(p.file);
    const cv::Mat bgr = uwtest::load_bgr(std::string("markers/opencv/") + p.file);
    int seed = 1;
    for (const Severity &s : severities) {
      const cv::Mat gray = hazy(bgr, s.contrast, s.blur, s.noise, seed++);
      const std::string what = std::string(p.file) + " contrast " + std::to_string(s.contrast);
      uwar::detect::ArucoDetector aruco(dict, cv::aruco::DetectorParameters());
      uwar::detect::UwArucoDetector uw(dict, uwar::detect::UwArucoParams{});
      uwar::Markers a, u, u2;
      aruco.detect(gray, a);
      uw.detect(gray, u);   // first frame: no mask yet
      uw.detect(gray, u2);  // second frame: masked by the first one's markers
      const auto aruco_ids = matched_ids(a, truth, 2.0, what + " aruco");
      const auto uw_ids = matched_ids(u, truth, 2.0, what + " uwaruco");
      const auto uw2_ids = matched_ids(u2, truth, 2.0, what + " uwaruco 2nd frame");
      for (int id : aruco_ids) EXPECT_TRUE(uw_ids.count(id)) << what << ": ArUco finds " << id << ", uwaruco not";
      EXPECT_GE(uw2_ids.size(), uw_ids.size()) << what << ": the mask lost markers";
      truth_total += (int) truth.size();
      aruco_total += (int) aruco_ids.size();
      uw_total += (int) uw_ids.size();
    }
  }
  RecordProperty("truth", truth_total);
  RecordProperty("aruco", aruco_total);
  RecordProperty("uwaruco", uw_total);
  // Measured: ArUco 62, uwaruco 162 of 174.
  EXPECT_GE(uw_total, aruco_total * 3 / 2) << "uwaruco " << uw_total << " vs ArUco " << aruco_total
                                           << " of " << truth_total;
}

// (b) Feedback: the thresholds follow the last frame's markers; none: no mask; reset().
TEST(UwArucoLib, FeedbackFollowsMarkers) {
  UW_REQUIRE_DATA();
  const Photo &p = kPhotos[0];
  auto dict = dictionary_of(p);
  cv::Mat gray = cv::imread(uwtest::data_path(std::string("markers/opencv/") + p.file), cv::IMREAD_GRAYSCALE);
  ASSERT_FALSE(gray.empty());
  // The paper's feedback, uncapped (the caps: below).
  uwar::detect::UwArucoParams params;
  params.brightness_cap = params.noise_cap = 255;
  uwar::detect::UwArucoDetector uw(dict, params);
  EXPECT_FALSE(uw.feedback().masking);

  uwar::Markers found;
  uw.detect(gray, found);
  ASSERT_EQ(found.size(), 6u);
  // Recompute what the detector should have taken from its markers.
  double dimmest_max = 255, lowest_contrast = 255;
  for (const auto &m : found) {
    std::vector<cv::Point2f> pts(m.corners.begin(), m.corners.end());
    cv::Rect box = cv::boundingRect(pts) & cv::Rect(0, 0, gray.cols, gray.rows);
    double lo, hi;
    cv::minMaxLoc(gray(box), &lo, &hi);
    dimmest_max = std::min(dimmest_max, hi);
    lowest_contrast = std::min(lowest_contrast, hi - lo);
  }
  ASSERT_TRUE(uw.feedback().masking);
  EXPECT_NEAR(uw.feedback().brightness_threshold, params.brightness_factor * dimmest_max, 2.5);
  EXPECT_NEAR(uw.feedback().noise_threshold, params.noise_factor * lowest_contrast, 2.5);
  const double bright = uw.feedback().brightness_threshold, noise = uw.feedback().noise_threshold;
  // At the defaults the thresholds are capped at what a marker needs to be found at all.
  {
    uwar::detect::UwArucoDetector capped(dict, uwar::detect::UwArucoParams{});
    uwar::Markers f;
    capped.detect(gray, f);
    ASSERT_TRUE(capped.feedback().masking);
    EXPECT_EQ(capped.feedback().brightness_threshold, std::min(bright, uwar::detect::UwArucoParams{}.brightness_cap));
    EXPECT_EQ(capped.feedback().noise_threshold, std::min(noise, uwar::detect::UwArucoParams{}.noise_cap));
  }

  // The light fades over a few frames (70 % contrast each step): the markers stay inside
  // the mask, and the thresholds come down with them.
  cv::Mat dim = gray.clone();
  for (int step = 0; step < 2; ++step) {
    dim.convertTo(dim, -1, 0.7, 10);
    uw.detect(dim, found);
    ASSERT_EQ(found.size(), 6u) << "step " << step << ": the last frame's mask hid dimmer markers";
  }
  EXPECT_LT(uw.feedback().brightness_threshold, 0.75 * bright);
  EXPECT_LT(uw.feedback().noise_threshold, 0.6 * noise);
  EXPECT_GT(uw.feedback().noise_threshold, 0.0);

  // A sudden drop to 30 % of that contrast is below the safety factor: the mask hides the
  // markers for one frame, masking switches off, and the next frame finds them again.
  cv::Mat dark;
  dim.convertTo(dark, -1, 0.3, 40);
  uw.detect(dark, found);
  EXPECT_TRUE(found.empty());
  EXPECT_FALSE(uw.feedback().masking);
  uw.detect(dark, found);
  EXPECT_EQ(found.size(), 6u);
  EXPECT_TRUE(uw.feedback().masking);

  // A frame with no marker: the next frame is searched without a mask.
  const cv::Mat empty(gray.size(), CV_8UC1, cv::Scalar(128));
  uw.detect(empty, found);
  EXPECT_TRUE(found.empty());
  EXPECT_FALSE(uw.feedback().masking);
  EXPECT_EQ(uw.feedback().noise_threshold, 0.0);

  uw.detect(gray, found);
  ASSERT_TRUE(uw.feedback().masking);
  uw.reset();
  EXPECT_FALSE(uw.feedback().masking);
  EXPECT_EQ(uw.feedback().brightness_threshold, 0.0);
}

// The mask really is applied: fixed thresholds nothing reaches hide every marker.
TEST(UwArucoLib, FixedMaskHidesWhatItMasks) {
  UW_REQUIRE_DATA();
  auto dict = dictionary_of(kPhotos[0]);
  cv::Mat gray = cv::imread(uwtest::data_path("markers/opencv/singlemarkersoriginal.jpg"), cv::IMREAD_GRAYSCALE);
  uwar::detect::UwArucoParams params;
  params.feedback = false;
  params.fixed_noise_threshold = 255;  // no block has a full 0..255 range
  uwar::detect::UwArucoDetector masked(dict, params);
  uwar::Markers found;
  masked.detect(gray, found);
  EXPECT_TRUE(found.empty());
  EXPECT_TRUE(masked.feedback().masking);
  params.fixed_noise_threshold = 40;  // the markers have ~200 levels of contrast
  uwar::detect::UwArucoDetector loose(dict, params);
  loose.detect(gray, found);
  EXPECT_EQ(found.size(), 6u);
}

// (c) Same input, same output: two detectors, and one detector after reset().
TEST(UwArucoLib, Deterministic) {
  UW_REQUIRE_DATA();
  const Photo &p = kPhotos[1];
  auto dict = dictionary_of(p);
  const cv::Mat gray = hazy(uwtest::load_bgr(std::string("markers/opencv/") + p.file), 0.15, 1.0, 2.0, 7);
  uwar::detect::UwArucoDetector a(dict, uwar::detect::UwArucoParams{}), b(dict, uwar::detect::UwArucoParams{});
  uwar::Markers ma, mb, mc;
  a.detect(gray, ma);
  b.detect(gray, mb);
  b.reset();
  b.detect(gray, mc);
  ASSERT_GT(ma.size(), 10u);
  for (const uwar::Markers *other : {&mb, &mc}) {
    ASSERT_EQ(other->size(), ma.size());
    for (size_t i = 0; i < ma.size(); ++i) {
      EXPECT_EQ((*other)[i].id, ma[i].id);
      for (int k = 0; k < 4; ++k) EXPECT_EQ((*other)[i].corners[k], ma[i].corners[k]);
    }
  }
}

// Frames larger than max-search-side are searched shrunk; corners still come out at full
// resolution (sub-pixel refined there): a 3x upscaled photo against the scaled truth,
// searched at half size (the default), at a third (a whole factor of 3, ARUco3's shrink at
// 1080p) and unshrunk.
TEST(UwArucoLib, LargeFrameSearchedShrunkCornersAtFullResolution) {
  UW_REQUIRE_DATA();
  for (int search_side : {960, 640, 0})
  for (const Photo &p : kPhotos) {
    SCOPED_TRACE("max_search_side " + std::to_string(search_side));
    auto dict = dictionary_of(p);
    cv::Mat gray = cv::imread(uwtest::data_path(std::string("markers/opencv/") + p.file), cv::IMREAD_GRAYSCALE);
    cv::Mat big;
    cv::resize(gray, big, cv::Size(), 3, 3, cv::INTER_CUBIC);  // 1920x1440
    uwar::detect::UwArucoParams params;
    params.max_search_side = search_side;
    uwar::detect::UwArucoDetector uw(dict, params);
    uwar::Markers found;
    uw.detect(big, found);
    const auto truth = ground_truth(p.file);
    // The truth is integer pixels of the photo in ArUco's convention (outermost dark pixel,
    // about half a pixel inside the edges' crossing): 1 px of rounding and 0.5 px of
    // convention in photo pixels, 3 px each here, plus cubic upscaling's ringing.
    const auto ids = matched_ids(found, truth, 3.0 * 1.75, std::string(p.file) + " x3", 3.f);
    EXPECT_EQ(ids.size(), truth.size()) << p.file;
    double sum = 0;
    std::map<int, const Truth *> by_id;
    for (const auto &t : truth) by_id[t.id] = &t;
    for (const auto &m : found) sum += max_axis_error(m, *by_id[m.id], 3.f);
    EXPECT_LT(sum / found.size(), 3.0 * 0.9) << p.file << ": mean corner error";
  }
}

// A large marker under motion blur (a hand-held camera close to the board): the contour's
// corners from the half-size search are off by more than 2 px, the refinement's old bound; the
// corners move further when the marker still reads on them, and land on the marker's corners.
TEST(UwArucoLib, ALargeBlurredMarkersCornersAreRefinedBeyondTheContoursError) {
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  cv::Mat bits;
  uwar::detect::cvaruco::draw_marker(*uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50), 3, 280, bits, 1);
  cv::Mat f(1080, 1920, CV_32FC1, cv::Scalar(190));
  cv::Mat m;
  bits.convertTo(m, CV_32FC1, (190 - 40) / 255.0, 40);
  m.copyTo(f(cv::Rect(800, 400, 280, 280)));
  // Motion blur along a diagonal, then the optics.
  cv::Mat k = cv::Mat::zeros(9, 9, CV_32FC1);
  for (int i = 0; i < 9; i++) k.at<float>(i, i) = 1.f / 9;
  cv::filter2D(f, f, -1, k);
  cv::GaussianBlur(f, f, cv::Size(), 1.5);
  cv::Mat noise(f.size(), CV_32FC1);
  cv::RNG rng(3);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.5);
  f += noise;
  cv::Mat g;
  f.convertTo(g, CV_8UC1);
  const cv::Point2f truth[4] = {{799.5f, 399.5f}, {1079.5f, 399.5f}, {1079.5f, 679.5f}, {799.5f, 679.5f}};
  auto worst = [&](const uwar::Marker &mk) {
    double e = 0;
    for (int i = 0; i < 4; i++) e = std::max(e, (double) cv::norm(mk.corners[i] - truth[i]));
    return e;
  };
  uwar::detect::UwArucoParams old_bound;
  old_bound.subpix_max_shift_cell = 0.0;
  uwar::detect::UwArucoDetector before(dict, old_bound), after(dict, uwar::detect::UwArucoParams{});
  uwar::Markers a, b;
  before.detect(g, a);
  after.detect(g, b);
  ASSERT_EQ(a.size(), 1u);
  ASSERT_EQ(b.size(), 1u);
  ASSERT_EQ(b[0].id, 3);
  std::printf("  worst corner error: %.2f px within 2 px of the contour, %.2f px now\n", worst(a[0]), worst(b[0]));
  ASSERT_GT(worst(a[0]), 3.0) << "the contour's corners are good enough: the frame tests nothing";
  EXPECT_LT(worst(b[0]), 1.5);
}

namespace {

// A 1920x1080 frame of `background` grey with DICT_6X6_50 markers (id, top-left, side, ink, and
// paper around it: a quarter side above and left, three quarters below and right, so that the
// card's outline is not centred on the marker's), blurred and with sensor noise (fixed seed).
struct Card {
  int id, x, y, side, ink, paper;
};
cv::Mat cards_frame(int background, const std::vector<Card> &cards, double noise, double blur) {
  cv::Mat f(1080, 1920, CV_32FC1, cv::Scalar(background));
  for (const Card &c : cards) {
    const int q = c.side / 4;
    f(cv::Rect(c.x - q, c.y - q, c.side + 4 * q, c.side + 4 * q)).setTo(c.paper);
    cv::Mat bits, m;
    uwar::detect::cvaruco::draw_marker(*uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50), c.id,
                                       c.side, bits, 1);
    bits.convertTo(m, CV_32FC1, (c.paper - c.ink) / 255.0, c.ink);
    m.copyTo(f(cv::Rect(c.x, c.y, c.side, c.side)));
  }
  if (blur > 0) cv::GaussianBlur(f, f, cv::Size(), blur);
  cv::Mat n(f.size(), CV_32FC1);
  cv::RNG rng(11);
  rng.fill(n, cv::RNG::NORMAL, 0.0, noise);
  f += n;
  cv::Mat g;
  f.convertTo(g, CV_8UC1);
  return g;
}

bool has_id(const uwar::Markers &m, int id) {
  return std::any_of(m.begin(), m.end(), [&](const uwar::Marker &k) { return k.id == id; });
}

}  // namespace

// A diver's torch: the marker in its spot is ten times brighter than the one beside it. The
// mask's thresholds from the bright one alone (0.5 x its maximum, 0.4 x its contrast) masked
// the dim one off in every later frame (the still scenes' env3 board: the centre marker found,
// the eight others never); they are capped at what a marker needs to be found at all.
TEST(UwArucoLib, AMarkerInATorchsSpotDoesNotMaskTheDimMarkerBesideItInTheNextFrame) {
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  const Card bright{1, 200, 300, 300, 20, 200}, dim{2, 1200, 300, 300, 20, 44};
  const cv::Mat alone = cards_frame(30, {bright}, 1.0, 1.0), both = cards_frame(30, {bright, dim}, 1.0, 1.0);
  uwar::Markers found;
  uwar::detect::UwArucoDetector fresh(dict, uwar::detect::UwArucoParams{});
  fresh.detect(both, found);
  ASSERT_TRUE(has_id(found, 1) && has_id(found, 2)) << "unmasked, the dim marker is not found: the frame tests nothing";
  uwar::detect::UwArucoDetector uw(dict, uwar::detect::UwArucoParams{});
  uw.detect(alone, found);
  ASSERT_EQ(found.size(), 1u);
  ASSERT_TRUE(uw.feedback().masking);
  uw.detect(both, found);
  EXPECT_TRUE(has_id(found, 1));
  EXPECT_TRUE(has_id(found, 2)) << "the bright marker's mask hid the dim one";
}

// A marker on a torch's dim side in video: Y 17 ink on Y 24 paper (video's black is 16). With
// a constant of 4 only the pixels whose window is more than half paper count as dark and its
// outline never closes; with dark-threshold the constant near black is 1 + (mean - black) / 4
// and the outline is a candidate, which the retry on the stretched patch decodes.
TEST(UwArucoLib, TheDarkThresholdClosesTheOutlineOfAMarkerSevenGreyLevelsAboveBlack) {
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  const cv::Mat g = cards_frame(16, {{5, 800, 200, 320, 17, 24}}, 0.5, 1.0);
  const uwar::Quad truth = {cv::Point2f(799.5f, 199.5f), cv::Point2f(1119.5f, 199.5f), cv::Point2f(1119.5f, 519.5f),
                            cv::Point2f(799.5f, 519.5f)};
  auto near_truth = [&](const uwar::Quad &q) {
    for (int r = 0; r < 4; r++) {
      double e = 0;
      for (int k = 0; k < 4; k++) e = std::max(e, (double) cv::norm(q[(k + r) % 4] - truth[k]));
      if (e < 4.0) return true;
    }
    return false;
  };
  for (bool dark : {false, true}) {
    uwar::detect::UwArucoParams p;
    p.dark_threshold = dark;
    uwar::detect::UwArucoDetector uw(dict, p);
    uwar::Markers found;
    uw.detect(g, found);
    bool candidate = std::any_of(found.begin(), found.end(), [&](const uwar::Marker &m) { return near_truth(m.corners); });
    for (const uwar::Quad &q : uw.rejected()) candidate = candidate || near_truth(q);
    EXPECT_EQ(candidate, dark) << "dark-threshold " << dark;
    uwar::detect::RejectedRetry retry(uwar::detect::Codebook::resolve("DICT_6X6_50", ""));
    retry.retry(g, uw.rejected(), found);
    EXPECT_EQ(has_id(found, 5), dark) << "dark-threshold " << dark;
  }
}

// The detector refuses params, naming the bad value in its message.
static void expect_refused(const uwar::detect::UwArucoParams &p, const std::string &named) {
  try {
    uwar::detect::UwArucoDetector d(uwar::detect::aruco_dictionary("DICT_6X6_50"), p);
    ADD_FAILURE() << "accepted: " << named;
  } catch (const uwar::Error &e) {
    EXPECT_NE(std::string(e.what()).find(named), std::string::npos) << e.what();
  }
}

TEST(UwArucoLib, BadParametersNameTheValue) {
  uwar::detect::UwArucoParams p;
  p.block_size = 1;
  expect_refused(p, "block size 1");
  p = uwar::detect::UwArucoParams{};
  p.threshold_windows = {9, 2};
  expect_refused(p, "threshold window 2");
  p = uwar::detect::UwArucoParams{};
  p.threshold_windows.clear();
  expect_refused(p, "no threshold window");
  p = uwar::detect::UwArucoParams{};
  p.max_search_side = 15;
  expect_refused(p, "max search side 15");
}

TEST(UwArucoLib, TinyAndFlatFramesFindNothing) {
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  uwar::detect::UwArucoDetector uw(dict, uwar::detect::UwArucoParams{});
  uwar::Markers found;
  for (cv::Size sz : {cv::Size(1, 1), cv::Size(7, 7), cv::Size(8, 8), cv::Size(3000, 9)}) {
    uw.detect(cv::Mat(sz, CV_8UC1, cv::Scalar(90)), found);
    EXPECT_TRUE(found.empty()) << sz;
    EXPECT_FALSE(uw.feedback().masking);
  }
}

// The element: every pass switched off is an error that says so, before any frame.
TEST(UwArucoElement, NoPassIsAnError) {
  cv::Mat img(120, 160, CV_8UC3, cv::Scalar(100, 120, 80));
  uwtest::RunResult r = uwtest::run_on_image(img, "GRAY8", "uwaruco window-small=0 window-medium=0 window-large=0");
  EXPECT_NE(r.error.find("every threshold window is 0"), std::string::npos) << r.error;
}

// A window of 1 or 2 (inside the property's range, which admits 0 = off) is refused at start
// naming the property the user set, not the library's parameter.
TEST(UwArucoElement, AWindowBelowThreeIsRefusedNamingItsProperty) {
  cv::Mat img(120, 160, CV_8UC3, cv::Scalar(100, 120, 80));
  uwtest::RunResult r = uwtest::run_on_image(img, "GRAY8", "uwaruco window-medium=2");
  EXPECT_NE(r.error.find("window-medium=2 is no threshold window"), std::string::npos) << r.error;
  EXPECT_EQ(r.buffers.size(), 0u);
}

// max-search-side reaches the detector: a size below 16 stops the element naming it.
TEST(UwArucoElement, MaxSearchSideIsChecked) {
  cv::Mat img(120, 160, CV_8UC3, cv::Scalar(100, 120, 80));
  uwtest::RunResult r = uwtest::run_on_image(img, "GRAY8", "uwaruco max-search-side=9");
  EXPECT_NE(r.error.find("max search side 9 is below 16"), std::string::npos) << r.error;
  uwtest::RunResult ok = uwtest::run_on_image(img, "GRAY8", "uwaruco max-search-side=0");
  EXPECT_EQ(ok.error, "");
}

// The element keeps following the markers over frames and survives property changes.
TEST(UwArucoElement, RepeatedFramesSameMarkers) {
  UW_REQUIRE_DATA();
  cv::Mat img = uwtest::load_bgr("markers/opencv/singlemarkersoriginal.jpg");
  uwtest::RunResult r = uwtest::run_on_image(img, "I420", "uwaruco dictionary=DICT_6X6_250", 4);
  ASSERT_EQ(r.error, "");
  ASSERT_EQ(r.buffers.size(), 4u);
  for (GstBuffer *b : r.buffers) EXPECT_EQ(uwtest::markers_of(b).size(), 6u);
}

// The decoder samples the canonical marker image itself (nearest pixel, 0 outside the
// frame) instead of calling warpPerspective, thresholds it with its own Otsu: the same
// id, hamming distance and margin as that OpenCV path, on 400 random perspective views
// of noisy markers, some reaching past the frame's edge.
TEST(MarkerDecoder, SameAsWarpPerspectiveAndOtsu) {
  auto dict = uwar::detect::aruco_dictionary("DICT_6X6_50");
  uwar::detect::DecodeParams params;
  uwar::detect::MarkerDecoder decoder(dict, params);
  cv::RNG rng(5);
  const int ppc = params.pixels_per_cell, n = dict->markerSize + 2, side = n * ppc;
  const int m = (int) std::lround(ppc * params.ignored_margin_per_cell), inner = ppc - 2 * m;
  int decoded = 0;
  for (int k = 0; k < 400; ++k) {
    // A marker with a white quiet zone, warped by a random perspective into a grey, noisy frame.
    cv::Mat marker, padded;
    uwar::detect::cvaruco::draw_marker(*dict, rng.uniform(0, 50), 80, marker, 1);
    cv::copyMakeBorder(marker, padded, 20, 20, 20, 20, cv::BORDER_CONSTANT, cv::Scalar(255));
    const cv::Point2f from[4] = {{20, 20}, {99, 20}, {99, 99}, {20, 99}};
    std::array<cv::Point2f, 4> quad;
    const float cx = rng.uniform(-20.f, 340.f), cy = rng.uniform(-20.f, 260.f), r = rng.uniform(12.f, 90.f);
    for (int c = 0; c < 4; ++c) {
      const double a = CV_PI / 2 * c + rng.uniform(-0.25, 0.25) + 0.3;
      quad[c] = {cx + (float) (r * std::cos(a) * rng.uniform(0.7, 1.3)), cy + (float) (r * std::sin(a) * rng.uniform(0.7, 1.3))};
    }
    cv::Mat frame(240, 320, CV_8UC1, cv::Scalar(rng.uniform(60, 160)));
    cv::Mat warped, mask;
    const cv::Matx33d to_frame = cv::getPerspectiveTransform(from, quad.data());
    cv::warpPerspective(padded, warped, to_frame, frame.size(), cv::INTER_LINEAR);
    cv::warpPerspective(cv::Mat(padded.size(), CV_8UC1, cv::Scalar(255)), mask, to_frame, frame.size(), cv::INTER_NEAREST);
    warped.copyTo(frame, mask);
    cv::Mat noise(frame.size(), CV_16SC1);
    rng.fill(noise, cv::RNG::NORMAL, 0, rng.uniform(0, 30));
    frame.convertTo(frame, CV_16S);
    frame += noise;
    frame.convertTo(frame, CV_8U);

    // OpenCV's way (what uwar did before).
    const cv::Point2f dst[4] = {{0.f, 0.f}, {side - 1.f, 0.f}, {side - 1.f, side - 1.f}, {0.f, side - 1.f}};
    cv::Mat canonical, thresh;
    cv::warpPerspective(frame, canonical, cv::getPerspectiveTransform(quad.data(), dst), cv::Size(side, side), cv::INTER_NEAREST);
    cv::Scalar mean, stddev;
    cv::meanStdDev(canonical, mean, stddev);
    bool ok = stddev[0] >= params.min_otsu_stddev;
    int id = -1, rotation = 0, hamming = 0;
    double margin = 0;
    if (ok) {
      const double t = cv::threshold(canonical, thresh, 125, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
      cv::Mat bits(n, n, CV_8UC1);
      double ws = 0, bs = 0;
      int whites = 0, blacks = 0, border = 0;
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
          const cv::Rect cell(x * ppc + m, y * ppc + m, inner, inner);
          const bool white = cv::countNonZero(thresh(cell)) > inner * inner / 2.0;
          const double avg = cv::mean(canonical(cell))[0];
          bits.at<uint8_t>(y, x) = white;
          if (white) ws += avg - t, ++whites;
          else bs += t - avg, ++blacks;
          if (white && (x == 0 || y == 0 || x == n - 1 || y == n - 1)) ++border;
        }
      margin = std::max(0.0, std::min(whites ? ws / whites : 0.0, blacks ? bs / blacks : 0.0));
      ok = border <= (int) (dict->markerSize * dict->markerSize * params.max_erroneous_border_rate);
      const cv::Mat in = bits(cv::Rect(1, 1, n - 2, n - 2)).clone();
      ok = ok && dict->identify(in, id, rotation, params.error_correction_rate);
      if (ok) hamming = dict->getDistanceToId(in, id, true);
    }
    uwar::detect::Decoded d;
    auto q = quad;
    ASSERT_EQ(decoder.decode(frame, q, d), ok) << "view " << k;
    if (!ok) continue;
    ++decoded;
    EXPECT_EQ(d.id, id) << "view " << k;
    EXPECT_EQ(d.hamming, hamming) << "view " << k;
    EXPECT_NEAR(d.margin, margin, 1e-3) << "view " << k;
    EXPECT_EQ(q[0], quad[(4 - rotation) % 4]) << "view " << k;
  }
  EXPECT_GT(decoded, 100);  // the comparison covers markers that decode, not only refusals
}

// uwaruco's border following gives cv::findContours(RETR_LIST, CHAIN_APPROX_NONE)'s
// contours point for point and in its order, on thresholded noise, markers, single pixels,
// one-pixel lines and nested holes, foreground touching the image edge included.
TEST(ContourFinder, SameAsOpenCV) {
  cv::RNG rng(21);
  uwar::imgproc::ContourFinder finder;
  cv::Mat bordered;
  size_t compared = 0;
  for (int k = 0; k < 80; ++k) {
    cv::Mat img(20 + k, 30 + 2 * k, CV_8UC1);
    rng.fill(img, cv::RNG::UNIFORM, 0, 256);
    if (k % 4 != 3) cv::GaussianBlur(img, img, cv::Size(0, 0), 0.5 + k % 5);
    cv::Mat binary;
    cv::adaptiveThreshold(img, binary, 255, cv::ADAPTIVE_THRESH_MEAN_C, cv::THRESH_BINARY_INV, 3 + 2 * (k % 6), 1);
    if (k % 5 == 0) {  // a marker, lines and lone pixels
      cv::Mat marker;
      uwar::detect::cvaruco::draw_marker(*uwar::detect::aruco_dictionary("DICT_6X6_50"), k % 50, 16, marker, 1);
      cv::Mat(255 - marker).copyTo(binary(cv::Rect(2, 2, 16, 16)));
      cv::line(binary, cv::Point(0, binary.rows - 1), cv::Point(binary.cols - 1, 0), cv::Scalar(255), 1);
      for (int i = 0; i < 10; ++i) binary.at<uint8_t>(rng.uniform(0, binary.rows), rng.uniform(0, binary.cols)) = 255;
    }
    std::vector<std::vector<cv::Point>> theirs;
    cv::findContours(binary.clone(), theirs, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
    cv::copyMakeBorder(binary, bordered, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    finder.find(bordered);
    ASSERT_EQ(finder.size(), theirs.size()) << "image " << k;
    for (size_t i = 0; i < theirs.size(); ++i) {
      const std::vector<cv::Point> mine(finder.points(i), finder.points(i) + finder.length(i));
      ASSERT_EQ(mine, theirs[i]) << "image " << k << ", contour " << i;
      ++compared;
    }
  }
  EXPECT_GT(compared, 5000u);
}

// uwaruco's box mean (uwar/imgproc/box_filter.hpp) gives cv::blur's pixels on noise and
// smooth images of odd and even sizes, windows 1 to 99.
TEST(BoxMean, SameAsOpenCV) {
  cv::RNG rng(9);
  std::vector<int> colsum;
  cv::Mat mine, theirs;
  for (int k = 0; k < 12; ++k) {
    cv::Mat img(37 + 2 * k, 64 + 2 * k, CV_8UC1);
    rng.fill(img, cv::RNG::UNIFORM, 0, 256);
    if (k % 2) cv::GaussianBlur(img, img, cv::Size(0, 0), 2);
    for (int w : {1, 3, 5, 9, 15, 17, 19, 35, 39, 69, 99}) {
      uwar::imgproc::box_mean(img, w, mine, colsum);
      cv::blur(img, theirs, cv::Size(w, w), cv::Point(-1, -1), cv::BORDER_REPLICATE);
      ASSERT_EQ(cv::norm(mine, theirs, cv::NORM_INF), 0) << "box " << w << " on image " << k;
    }
  }
}

// uwaruco's area shrinking (uwar/imgproc/resize.hpp) gives cv::resize INTER_AREA's pixels: by
// whole factors (1080p -> 640x360), where OpenCV rounds its integer block sums (half to even),
// and through OpenCV's own call by 2 and by factors that are not whole (1280x720 -> 960x540,
// uwaruco at 720p).
TEST(AreaResize, SameAsOpenCV) {
  cv::RNG rng(9);
  cv::Mat mine, theirs;
  uwar::imgproc::AreaResizeScratch area;
  for (const auto &sizes : std::vector<std::pair<cv::Size, cv::Size>>{{{1280, 720}, {960, 540}}, {{1366, 768}, {960, 540}},
                                                                        {{100, 77}, {61, 50}}, {{33, 17}, {10, 9}},
                                                                        {{2560, 1440}, {960, 540}}, {{1920, 1080}, {640, 360}},
                                                                        {{1920, 1440}, {640, 480}}, {{3840, 2160}, {960, 540}},
                                                                        {{99, 30}, {33, 10}}, {{150, 90}, {50, 45}},
                                                                        {{120, 84}, {40, 84}}, {{30, 600}, {10, 6}},
                                                                        {{1920, 1080}, {960, 540}}, {{1000, 1000}, {200, 200}},
                                                                        {{640, 480}, {8, 6}}}) {
    cv::Mat img(sizes.first, CV_8UC1);
    rng.fill(img, cv::RNG::UNIFORM, 0, 256);
    uwar::imgproc::area_resize(img, sizes.second, mine, area);
    cv::resize(img, theirs, sizes.second, 0, 0, cv::INTER_AREA);
    ASSERT_EQ(cv::norm(mine, theirs, cv::NORM_INF), 0) << "area " << sizes.first << " -> " << sizes.second;
  }
}

// The allocation-free matcher gives what cv::aruco::Dictionary::identify and
// getDistanceToId give: the same id, rotation and distance, for every marker of six
// dictionaries at four rotations with 0..4 flipped bits, and for random bit patterns.
TEST(DictionaryCodes, SameAsOpenCV) {
  cv::RNG rng(11);
  int compared = 0;
  for (const char *name : {"DICT_4X4_50", "DICT_5X5_100", "DICT_6X6_250", "DICT_7X7_50",
                           "DICT_ARUCO_ORIGINAL", "DICT_APRILTAG_36h11"}) {
    auto dict = uwar::detect::aruco_dictionary(name);
    uwar::detect::DictionaryCodes codes(*dict);
    const int n = dict->markerSize;
    auto check = [&](const cv::Mat &bits) {
      for (double rate : {0.0, 0.6, 1.0}) {
        int id_cv = -2, rot_cv = -2, id = -3, rot = -3;
        const bool ok_cv = dict->identify(bits, id_cv, rot_cv, rate);
        const bool ok = codes.identify(bits, rate, id, rot);
        ASSERT_EQ(ok, ok_cv) << name;
        if (ok) {
          ASSERT_EQ(id, id_cv) << name;
          ASSERT_EQ(rot, rot_cv) << name;
          ASSERT_EQ(codes.distance(bits, id), dict->getDistanceToId(bits, id, true)) << name;
        }
      }
      const int other = rng.uniform(0, dict->bytesList.rows);
      ASSERT_EQ(codes.distance(bits, other), dict->getDistanceToId(bits, other, true)) << name;
      ++compared;
    };
    for (int id = 0; id < std::min(dict->bytesList.rows, 50); ++id) {
      cv::Mat bits = cv::aruco::Dictionary::getBitsFromByteList(dict->bytesList.rowRange(id, id + 1), n);
      for (int r = 0; r < 4; ++r) {
        cv::Mat b = bits.clone();
        for (int f = 0; f < r; ++f) b.at<uint8_t>(rng.uniform(0, n), rng.uniform(0, n)) ^= 1;
        check(b);
        cv::rotate(bits, bits, cv::ROTATE_90_CLOCKWISE);
      }
    }
    for (int k = 0; k < 200; ++k) {
      cv::Mat b(n, n, CV_8UC1);
      rng.fill(b, cv::RNG::UNIFORM, 0, 2);
      check(b);
    }
    // A non-continuous view (as the decoder's inner cells): same answers.
    cv::Mat big(n + 2, n + 2, CV_8UC1, cv::Scalar(0));
    cv::aruco::Dictionary::getBitsFromByteList(dict->bytesList.rowRange(3, 4), n).copyTo(big(cv::Rect(1, 1, n, n)));
    int id = -1, rot = -1;
    ASSERT_TRUE(codes.identify(big(cv::Rect(1, 1, n, n)), 0.6, id, rot));
    EXPECT_EQ(id, 3);
    EXPECT_EQ(rot, 0);
  }
  EXPECT_GT(compared, 2000);
}
