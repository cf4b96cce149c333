// uwauto: the online choice of the enhancement (uwar::enhance::AutoChooser) on simulated
// detector rewards, the region stretch, and the element in front of real detectors.
#include <dirent.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <random>

#include <gst/app/gstappsrc.h>
#include <gst/gst.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "testutil.h"
#include "uwar/detect/aruco_detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/enhance/auto.hpp"
#include "uwar/detect/quad_decoder.hpp"
#include "uwar/detect/uwaruco_detector.hpp"

using uwar::enhance::AutoChooser;
namespace ue = uwar::enhance;
namespace ud = uwar::detect;

namespace {

// A simulated detector: each arm finds a mean number of markers that depends on the water
// (phase), with the camera's effect shared by all arms (the number visible changes slowly)
// and one marker of per-frame luck.
struct Water {
  std::array<double, ue::kAutoArmCount> mean;
};

// The tables give the default arms' means in the order none, clahe2, clahe4, deblur1, deblur4,
// then the WB arms at the luma stretches' places (stretch: wb, mbstretch: mbwb).
double simulate(const Water &w, int arm, uint64_t frame, std::mt19937 &rng) {
  const double visible = 0.8 + 0.2 * std::sin(frame / 40.0);  // the camera moves
  std::bernoulli_distribution luck(0.5);
  const int at = arm == ue::kAutoWb ? ue::kAutoStretch : arm == ue::kAutoMbwb ? ue::kAutoMarkerStretch : arm;
  return std::max(0.0, std::round(w.mean[at] * visible + (luck(rng) ? 0.5 : -0.5)));
}

// Runs the chooser over frames [from, to) with the feedback one frame late (as in a pipeline:
// the detector's report of frame N arrives after frame N + 1 was chosen... or before; both).
double run_phase(AutoChooser &c, const Water &w, uint64_t from, uint64_t to, std::mt19937 &rng,
                 std::vector<int> &incumbents, int delay = 1) {
  double total = 0;
  std::vector<std::pair<uint64_t, double>> pending;
  for (uint64_t f = from; f < to; f++) {
    const int arm = c.choose(f);
    const double r = simulate(w, arm, f, rng);
    total += r;
    pending.push_back({f, r});
    while (!pending.empty() && pending.front().first + delay <= f) {
      c.feedback(pending.front().first, pending.front().second);
      pending.erase(pending.begin());
    }
    incumbents.push_back(c.incumbent());
  }
  for (auto &p : pending) c.feedback(p.first, p.second);
  return total;
}

}  // namespace

TEST(AutoChooser, KeepsTheIncumbentWhenNothingIsBetter) {
  AutoChooser c;
  std::mt19937 rng(1);
  Water same;
  same.mean.fill(6.0);
  std::vector<int> inc;
  run_phase(c, same, 0, 2000, rng, inc);
  // Every arm equal: any switch is noise; there must be few, and none in the last half.
  EXPECT_LE(c.switches(), 3u);
  for (size_t i = 1000; i < inc.size(); i++) ASSERT_EQ(inc[i], inc[1000]) << "switched at frame " << i;
}

TEST(AutoChooser, FindsTheBestArmAndAdaptsWithin200FramesWhenTheWaterChanges) {
  AutoChooser c;
  std::mt19937 rng(7);
  Water clear, murky;
  clear.mean = {8, 7, 6, 7, 5, 7.5, 7};   // none is best
  murky.mean = {4, 7, 6, 4, 3, 5, 5};     // CLAHE 2 is best
  std::vector<int> inc;
  const double got_clear = run_phase(c, clear, 0, 600, rng, inc);
  EXPECT_EQ(c.incumbent(), ue::kAutoNone);
  const double got_murky = run_phase(c, murky, 600, 1400, rng, inc);
  int adapted = -1;
  for (size_t i = 600; i < inc.size(); i++)
    if (inc[i] == ue::kAutoClahe2) {
      adapted = (int) (i - 600);
      break;
    }
  ASSERT_GE(adapted, 0) << "never switched to clahe2 after the water changed";
  EXPECT_LE(adapted, 200) << "took " << adapted << " frames";
  for (size_t i = 600 + adapted; i < inc.size(); i++) ASSERT_EQ(inc[i], ue::kAutoClahe2) << "left clahe2 at " << i;
  // Never much worse than the best fixed arm: the share of the best fixed arm's markers.
  std::mt19937 rng2(7);
  double best_clear = 0, best_murky = 0;
  for (uint64_t f = 0; f < 600; f++) best_clear += simulate(clear, ue::kAutoNone, f, rng2);
  for (uint64_t f = 600; f < 1400; f++) best_murky += simulate(murky, ue::kAutoClahe2, f, rng2);
  std::printf("  clear: %.0f of the best fixed %.0f; murky: %.0f of %.0f (adapted in %d frames)\n", got_clear,
              best_clear, got_murky, best_murky, adapted);
  EXPECT_GE(got_clear, 0.95 * best_clear);
  EXPECT_GE(got_murky, 0.90 * best_murky);  // includes the frames before it adapted
}

// An incumbent that finds nothing and one arm that finds a marker on a quarter of the frames
// (env4 with aruco3 on session 6's scenes: only deblur 4 found any, 0.26 a frame): the chooser
// switches to it within 200 frames and keeps at least half of what deblur 4 alone finds; arms
// alike at that rate do not make it switch back and forth.
TEST(AutoChooser, SwitchesFromAnArmThatFindsNothingToOneThatFindsAQuarterMarkerAFrame) {
  auto run = [](double others, uint64_t frames, int &found, int &switched_at, double sparse_share = AutoChooser::Config().sparse) {
    AutoChooser::Config cfg;
    cfg.sparse = sparse_share;
    AutoChooser c(cfg);
    std::mt19937 rng(11);
    std::bernoulli_distribution sparse(0.26), other(others);
    found = 0;
    switched_at = -1;
    for (uint64_t f = 0; f < frames; f++) {
      const int arm = c.choose(f);
      const double r = arm == ue::kAutoDeblur4 ? sparse(rng) : (others > 0 ? other(rng) : 0);
      found += (int) r;
      c.feedback(f, r);
      if (switched_at < 0 && c.incumbent() == ue::kAutoDeblur4) switched_at = (int) f;
    }
    return c.switches();
  };
  int found = 0, at = -1;
  run(0.0, 300, found, at, 1.0);  // one margin and one least spread for all (session 6)
  std::printf("  with one margin for all: switched at frame %d, %d markers\n", at, found);
  run(0.0, 300, found, at);
  std::printf("  switched to deblur4 at frame %d, %d markers of about 78\n", at, found);
  ASSERT_GE(at, 0) << "never switched";
  EXPECT_LE(at, 200);
  EXPECT_GE(found, 39);
  // All arms alike at that rate: switches are noise, and few.
  const uint64_t noise = run(0.26, 2000, found, at);
  std::printf("  equal sparse arms: %llu switches in 2000 frames\n", (unsigned long long) noise);
  EXPECT_LE(noise, 10u);
}

// An approach from far (env2): for 200 frames no arm finds anything, then the markers come
// into view, CLAHE 4 finding twice what the others do. Probes while nothing is in view say
// nothing (not counted, and every arm is tried in turn): over 20 seeds the chooser is on
// CLAHE 4 before the clip ends in at least 12 (15 measured) and keeps 0.62 (0.70) of what CLAHE 4 alone
// finds after the first marker, lag included. (Before: the 200 frames of zero differences
// outweighed the gain: CLAHE 4 never chosen in 20 of 20, half of its markers.)
TEST(AutoChooser, WhenTheMarkersComeIntoViewLateEveryArmIsStillUntriedAndTheBestIsChosen) {
  int within = 0;
  double got = 0, best = 0;
  for (unsigned seed = 1; seed <= 20; seed++) {
    AutoChooser c;
    std::mt19937 rng(seed), rng2(seed);
    Water approach;
    approach.mean = {2, 2.5, 4, 2, 1.5, 2, 2};
    std::vector<int> inc;
    for (uint64_t f = 0; f < 200; f++) {  // nothing in view: no arm finds anything
      c.choose(f);
      c.feedback(f, 0);
      inc.push_back(c.incumbent());
    }
    got += run_phase(c, approach, 200, 300, rng, inc);
    for (uint64_t f = 200; f < 300; f++) best += simulate(approach, ue::kAutoClahe4, f, rng2);
    int at = -1;
    for (size_t i = 200; i < inc.size() && at < 0; i++)
      if (inc[i] == ue::kAutoClahe4) at = (int) (i - 200);
    within += at >= 0;
  }
  std::printf("  on clahe4 before the end in %d of 20; %.0f of %.0f markers\n", within, got, best);
  EXPECT_GE(within, 12);
  EXPECT_GE(got, 0.62 * best);
}

// An arm 20 % better than the incumbent from the start (3.6 against 3 markers a frame): once
// its first probes show a gain, it is probed at promising_share until the gain is confirmed,
// not at the 5 % that leaves a 10-s clip a probe every 60 frames after the warm-up (env2 with
// arucodetect: CLAHE 4 over CLAHE 2). On CLAHE 4 within 150 frames in at least 12 of 20 seeds
// (13 measured; before: 10 of 20).
TEST(AutoChooser, AnArmThatLooksBetterIsProbedMoreOftenUntilItsGainIsConfirmed) {
  int within = 0;
  for (unsigned seed = 1; seed <= 20; seed++) {
    AutoChooser c;
    std::mt19937 rng(seed);
    Water w;
    w.mean.fill(3.0);
    w.mean[ue::kAutoClahe4] = 3.6;
    std::vector<int> inc;
    run_phase(c, w, 0, 300, rng, inc, /*delay=*/0);
    int at = -1;
    for (size_t i = 0; i < inc.size() && at < 0; i++)
      if (inc[i] == ue::kAutoClahe4) at = (int) i;
    within += at >= 0 && at <= 150;
  }
  std::printf("  on clahe4 within 150 frames in %d of 20 seeds\n", within);
  EXPECT_GE(within, 12);
}

TEST(AutoChooser, LateOrMissingReportsAreMatchedByFrameNumber) {
  AutoChooser c;
  std::mt19937 rng(3);
  Water w;
  w.mean = {3, 8, 6, 3, 3, 3, 3};
  std::vector<int> inc;
  run_phase(c, w, 0, 400, rng, inc, /*delay=*/3);
  EXPECT_EQ(c.incumbent(), ue::kAutoClahe2);
  // Reports for frames never chosen, or far in the past, change nothing.
  const double s = c.score(ue::kAutoNone);
  c.feedback(100000, 50);
  c.feedback(5, 50);
  EXPECT_EQ(c.score(ue::kAutoNone), s);
}

TEST(AutoChooser, ProbeShareZeroNeverChanges) {
  AutoChooser::Config cfg;
  cfg.probe_share = 0;
  cfg.warmup_share = 0;
  cfg.initial = ue::kAutoDeblur1;
  AutoChooser c(cfg);
  for (uint64_t f = 0; f < 300; f++) {
    ASSERT_EQ(c.choose(f), ue::kAutoDeblur1);
    c.feedback(f, 1);
  }
}

TEST(StretchRegions, StretchesOnlyAroundTheQuadsByTheirOwnHistogram) {
  cv::Mat y(200, 300, CV_8UC1, cv::Scalar(128));
  cv::rectangle(y, cv::Rect(50, 50, 40, 40), cv::Scalar(120), cv::FILLED);
  cv::rectangle(y, cv::Rect(60, 60, 20, 20), cv::Scalar(125), cv::FILLED);
  cv::Mat before = y.clone();
  // A quad around the first square, in a frame of half the size.
  const std::vector<float> quads = {25, 25, 45, 25, 45, 45, 25, 45};
  const int n = ue::stretch_regions(y, quads, 150, 100, 0.0, 1.0, 99.0, 16, 0.25);
  EXPECT_EQ(n, 1);
  EXPECT_EQ(y.at<uint8_t>(55, 55), 0);      // the darkest of the region -> 0
  EXPECT_EQ(y.at<uint8_t>(150, 250), 128);  // outside: untouched
  EXPECT_GT(y.at<uint8_t>(70, 70), 100);    // 125 in 120..128 -> ~159
  EXPECT_LT(y.at<uint8_t>(70, 70), 200);
  // The budget bounds the area: with 1 % of the frame the region is skipped.
  cv::Mat y2 = before.clone();
  EXPECT_EQ(ue::stretch_regions(y2, quads, 150, 100, 0.0, 1.0, 99.0, 16, 0.01), 0);
  EXPECT_EQ(cv::norm(y2, before, cv::NORM_INF), 0);
  // Garbage quads (non-finite, outside) are skipped, not a crash.
  const std::vector<float> bad = {NAN, 0, 1, 1, 2, 2, 3, 3, -500, -500, -400, -500, -400, -400, -500, -400};
  EXPECT_EQ(ue::stretch_regions(y2, bad, 150, 100, 0.3, 1.0, 99.0, 16, 0.25), 0);
}

// A protected probe: the probe's enhancement everywhere but around the incumbent's markers,
// where the frame is the incumbent's (computed on the whole frame), pixel for pixel.
TEST(AutoEnhancer, AProtectedProbeKeepsTheIncumbentsEnhancementAroundItsMarkers) {
  cv::Mat src(240, 320, CV_8UC1);
  cv::RNG rng(5);
  rng.fill(src, cv::RNG::UNIFORM, 60, 140);
  cv::GaussianBlur(src, src, cv::Size(), 2.0);
  // One marker's quad, in a 640x480 report (twice the plane's size).
  const std::vector<float> quad = {200, 160, 280, 160, 280, 240, 200, 240};
  const cv::Rect box(90, 70, 61, 61);  // 100..140 grown by a quarter of 40 px, in plane pixels
  for (int keep : {(int) ue::kAutoNone, (int) ue::kAutoDeblur1}) {
    ue::AutoEnhancer e, ref;
    cv::Mat probe = src.clone(), kept = src.clone(), got = src.clone();
    ref.apply(probe, ue::kAutoClahe4, quad, 640, 480);
    ref.apply(kept, keep, quad, 640, 480);
    EXPECT_EQ(e.apply_protected(got, ue::kAutoClahe4, keep, quad, 640, 480, 0.25), 1);
    cv::Mat inside = cv::Mat::zeros(src.size(), CV_8UC1);
    inside(box).setTo(255);
    cv::Mat diff_in, diff_out;
    cv::absdiff(got, kept, diff_in);
    cv::absdiff(got, probe, diff_out);
    diff_in.setTo(0, ~inside);
    diff_out.setTo(0, inside);
    EXPECT_EQ(cv::countNonZero(diff_in), 0) << "keep " << keep << ": the box is not the incumbent's";
    EXPECT_EQ(cv::countNonZero(diff_out), 0) << "keep " << keep << ": outside the box is not the probe's";
    ASSERT_GT(cv::norm(probe, kept, cv::NORM_L1), 0.0);
  }
  // No marker to protect: the probe on the whole frame.
  ue::AutoEnhancer e, ref;
  cv::Mat a = src.clone(), b = src.clone();
  ref.apply(a, ue::kAutoClahe4, {}, 640, 480);
  EXPECT_EQ(e.apply_protected(b, ue::kAutoClahe4, ue::kAutoNone, {}, 640, 480, 0.25), 0);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
}

TEST(MarkerTrust, AnIdSeenInRecentFramesCountsMoreThanANewOne) {
  ue::MarkerTrust t(12, 0.5);
  const int a[] = {3, 7};
  EXPECT_DOUBLE_EQ(t.score(0, a, 2), 1.0);   // both new
  EXPECT_DOUBLE_EQ(t.score(1, a, 2), 2.0);   // both seen in frame 0
  const int b[] = {3, 40};
  EXPECT_DOUBLE_EQ(t.score(20, b, 2), 1.0);  // 3 last seen 19 frames ago, 40 new
}

namespace {

// A 640x480 grey frame with a black and a white band (so a global stretch changes nothing)
// and one DICT_6X6_50 marker (id 7, 160 px) on a 300 px card: ink and paper grey levels, then
// a Gaussian blur and sensor noise on the card (fixed seed).
cv::Mat marker_frame(int ink, int paper, double noise, double blur) {
  cv::Mat f(480, 640, CV_8UC1, cv::Scalar(110));
  f(cv::Rect(0, 0, 100, 480)).setTo(0);
  f(cv::Rect(540, 0, 100, 480)).setTo(255);
  cv::Mat bits;
  uwar::detect::cvaruco::draw_marker(*uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50), 7, 160, bits, 1);
  cv::Mat card(300, 300, CV_32FC1, cv::Scalar(paper)), m;
  bits.convertTo(m, CV_32FC1, (paper - ink) / 255.0, ink);
  m.copyTo(card(cv::Rect(70, 70, 160, 160)));
  if (blur > 0) cv::GaussianBlur(card, card, cv::Size(), blur);
  cv::Mat n(card.size(), CV_32FC1);
  cv::RNG rng(1);
  rng.fill(n, cv::RNG::NORMAL, 0.0, noise);
  card += n;
  card.convertTo(f(cv::Rect(170, 90, 300, 300)), CV_8UC1);
  cv::Mat bgr;
  cv::cvtColor(f, bgr, cv::COLOR_GRAY2BGR);
  return bgr;
}

int markers_with_id(GstBuffer *b, int id) {
  int n = 0;
  for (const auto &m : uwtest::markers_of(b))
    if (m.id == id) n++;
  return n;
}

const char *kDetector = "arucodetect dictionary=DICT_6X6_50";

}  // namespace

// The premise, checked: with each other enhancement alone the detector misses the marker.
TEST(UwAuto, AFrameWhoseMarkerOnlyClaheRevealsIsFoundThroughUwauto) {
  const cv::Mat frame = marker_frame(96, 112, 2, 2);
  for (const char *arm : {"none", "deblur1", "deblur4", "stretch", "mbstretch", "wb", "mbwb", "clahe2", "clahe4"}) {
    uwtest::RunResult r = uwtest::run_on_image(frame, "GRAY8",
        std::string("uwauto arms=") + arm + " initial=" + arm + " retry-regions=false ! " + kDetector, 2);
    ASSERT_EQ(r.error, "") << arm;
    const int found = markers_with_id(r.buffers.back(), 7);
    std::printf("  %-10s alone: %d\n", arm, found);
    if (std::string(arm).rfind("clahe", 0) == 0) EXPECT_EQ(found, 1) << "CLAHE must reveal the marker";
    else EXPECT_EQ(found, 0) << arm << " reveals the marker too: the frame does not test the choice";
  }
  uwtest::RunResult r = uwtest::run_on_image(frame, "GRAY8",
      std::string("uwauto name=a post-messages=true ! ") + kDetector, 60);
  ASSERT_EQ(r.error, "");
  ASSERT_EQ(r.buffers.size(), 60u);
  int first = -1, found_last30 = 0;
  for (size_t i = 0; i < r.buffers.size(); i++) {
    const int n = markers_with_id(r.buffers[i], 7);
    if (n && first < 0) first = (int) i;
    if (i >= 30) found_last30 += n;
  }
  std::printf("  first found on frame %d, then on %d of the last 30\n", first, found_last30);
  EXPECT_GE(first, 0);
  // Settled on CLAHE; probes of the other arms (4 frames each, 30 % of the first 90 frames)
  // may miss it.
  EXPECT_GE(found_last30, 22) << "uwauto must settle on CLAHE";
  // The choice is reported per frame.
  int msgs = 0;
  std::string last_choice;
  for (GstStructure *s : r.messages)
    if (gst_structure_has_name(s, "uw-auto")) {
      msgs++;
      last_choice = gst_structure_get_string(s, "incumbent");
    }
  EXPECT_EQ(msgs, 60);
  EXPECT_TRUE(last_choice == "clahe2" || last_choice == "clahe4") << last_choice;
}

// A synthetic clip: clear water (every enhancement finds the marker) for 60 frames, then
// murky (only CLAHE does) for 150: the choice moves to CLAHE within 90 frames (3 s).
TEST(UwAuto, TheChoiceAdaptsWithin90FramesWhenTheWaterChanges) {
  std::vector<cv::Mat> frames;
  const cv::Mat clear = marker_frame(20, 230, 2, 0), murky = marker_frame(96, 112, 2, 2);
  for (int i = 0; i < 60; i++) frames.push_back(clear);
  for (int i = 0; i < 150; i++) frames.push_back(murky);
  uwtest::RunResult r = uwtest::run_launch(
      std::string("appsrc name=src ! videoconvert ! video/x-raw,format=GRAY8 ! uwauto post-messages=true ! ") +
          kDetector + " ! appsink name=sink",
      frames, "video/x-raw,format=BGR,width=640,height=480,framerate=30/1");
  ASSERT_EQ(r.error, "");
  ASSERT_EQ(r.buffers.size(), frames.size());
  int clear_found = 0;
  for (int i = 0; i < 60; i++) clear_found += markers_with_id(r.buffers[i], 7);
  EXPECT_GE(clear_found, 58);  // a probe may miss, at most a few
  std::vector<std::string> incumbent(frames.size());
  for (GstStructure *s : r.messages)
    if (gst_structure_has_name(s, "uw-auto")) {
      guint64 f = 0;
      gst_structure_get_uint64(s, "frame", &f);
      if (f < incumbent.size()) incumbent[f] = gst_structure_get_string(s, "incumbent");
    }
  int adapted = -1;
  for (size_t i = 60; i < frames.size(); i++)
    if (incumbent[i].rfind("clahe", 0) == 0) {
      adapted = (int) i - 60;
      break;
    }
  std::printf("  adapted %d frames after the change\n", adapted);
  ASSERT_GE(adapted, 0);
  EXPECT_LE(adapted, 90);
  int murky_found = 0;
  for (size_t i = 60 + adapted + 1; i < frames.size(); i++) murky_found += markers_with_id(r.buffers[i], 7);
  EXPECT_GE(murky_found, (int) (frames.size() - 60 - adapted - 1) * 9 / 10);
}

// uwauto holds no frame: a live pipeline reports the same latency with and without it.
TEST(UwAuto, LatencyQueryUnchanged) {
  auto latency_of = [](const std::string &middle) {
    GError *err = nullptr;
    GstElement *p = gst_parse_launch(("videotestsrc is-live=true ! video/x-raw,format=GRAY8,width=320,height=240,"
                                      "framerate=30/1 ! " + middle + "fakesink sync=true").c_str(), &err);
    EXPECT_TRUE(p && !err);
    gst_element_set_state(p, GST_STATE_PLAYING);
    gst_element_get_state(p, nullptr, nullptr, 5 * GST_SECOND);
    GstQuery *q = gst_query_new_latency();
    gboolean live = FALSE;
    GstClockTime lo = 0, hi = 0;
    EXPECT_TRUE(gst_element_query(p, q));
    gst_query_parse_latency(q, &live, &lo, &hi);
    gst_query_unref(q);
    gst_element_set_state(p, GST_STATE_NULL);
    gst_object_unref(p);
    return std::make_tuple(live, lo, hi);
  };
  const auto without = latency_of(std::string(kDetector) + " ! ");
  const auto with = latency_of(std::string("uwauto ! ") + kDetector + " ! ");
  EXPECT_TRUE(std::get<0>(with));
  EXPECT_EQ(std::get<1>(with), std::get<1>(without));
  EXPECT_EQ(std::get<2>(with), std::get<2>(without));
}

TEST(UwAuto, BadArmsFailAtStartWithAClearError) {
  const cv::Mat frame = marker_frame(20, 230, 2, 0);
  uwtest::RunResult r = uwtest::run_on_image(frame, "GRAY8", "uwauto arms=none,sharpen", 1);
  EXPECT_NE(r.error.find("sharpen"), std::string::npos) << r.error;
  uwtest::RunResult r2 = uwtest::run_on_image(frame, "GRAY8", "uwauto arms=none,clahe2 initial=deblur1", 1);
  EXPECT_NE(r2.error.find("initial"), std::string::npos) << r2.error;
}

// Arms that leave none out start with the first of them: the default initial (none) made
// `arms=clahe2,clahe4` fail at start unless initial was set too (found by a new user).
TEST(UwAuto, ArmsWithoutNoneStartWithTheFirstArmListed) {
  const cv::Mat frame = marker_frame(20, 230, 2, 0);
  uwtest::RunResult r = uwtest::run_on_image(frame, "GRAY8", "uwauto arms=clahe4,clahe2 probe-share=0 post-messages=true", 2);
  ASSERT_EQ(r.error, "");
  int seen = 0;
  for (GstStructure *m : r.messages)
    if (gst_structure_has_name(m, "uw-auto")) {
      EXPECT_STREQ(gst_structure_get_string(m, "choice"), "clahe4");
      ++seen;
    }
  EXPECT_EQ(seen, 2);
}

// Behind uwaruco, which carries its threshold mask from frame to frame, a probe is a block of 3
// frames; behind a detector without such state (OpenCV's) one frame, compared with its
// neighbours. (Session 10's one-frame probes cost env2 with uwaruco 1,068 -> 1,020 markers.)
TEST(UwAuto, BehindUwarucoAProbeIsABlockOfThreeFramesAndBehindArucodetectOneFrame) {
  const cv::Mat frame = marker_frame(96, 112, 2, 2);
  for (const auto &[detector, length] : std::vector<std::pair<std::string, int>>{
           {"uwaruco dictionary=DICT_6X6_50", 3}, {kDetector, 1},
           // uwtrack behind the detector reports too (the detector passes its event on): the
           // nearest detector steers; each change of name reset the chooser, twice a frame.
           {"uwaruco dictionary=DICT_6X6_50 ! uwtrack", 3}}) {
    uwtest::RunResult r = uwtest::run_on_image(frame, "GRAY8", "uwauto post-messages=true ! " + detector, 90);
    ASSERT_EQ(r.error, "") << detector;
    std::vector<int> probe(90, 0);
    for (GstStructure *s : r.messages)
      if (gst_structure_has_name(s, "uw-auto")) {
        guint64 f = 0;
        gboolean is_probe = FALSE;
        gst_structure_get_uint64(s, "frame", &f);
        gst_structure_get_boolean(s, "probe", &is_probe);
        if (f < probe.size()) probe[f] = is_probe;
      }
    std::map<int, int> runs;  // probe run length -> count, after the first report reconfigured
    for (int i = 5, n = 0; i < 90; i++) {
      if (probe[i]) n++;
      if ((!probe[i] || i == 89) && n) runs[n]++, n = 0;
    }
    std::string seen;
    for (auto &[len, count] : runs) seen += std::to_string(len) + "x" + std::to_string(count) + " ";
    std::printf("  %s: probe runs %s\n", detector.c_str(), seen.c_str());
    ASSERT_FALSE(runs.empty()) << detector << " never probed";
    for (auto &[len, count] : runs) EXPECT_EQ(len, length) << detector;
  }
}

// ---- The colour arms (wb, mbwb): the colour elements' code, on the frame's R, G and B.

namespace {

// A 640x480 blue-green underwater frame (BGR out), with a black and a white band on all three
// channels (so the whole frame's white balance changes nothing) and two DICT_6X6_50 markers of
// 120 px on cards of the water's colour: id 3 on the left, plain black on white seen through the
// water (R 12 -> 20, G 40 -> 140, B 50 -> 160), which every enhancement finds; id 9 on the right,
// whose ink differs from its paper in the red channel only (R 13 -> 21; G, B as the water's:
// veiled), a luma contrast of under 3 grey levels. MBUWWB stretches the channels by the
// histograms over id 3 (red 12..20 to 0..255): id 9's red difference becomes ~250, its luma ~75.
// Sensor noise 0.7 per channel (fixed seed).
cv::Mat red_only_marker_frame() {
  cv::Mat rgb(480, 640, CV_32FC3, cv::Scalar(16, 90, 105));
  rgb(cv::Rect(0, 0, 100, 480)).setTo(cv::Scalar(0, 0, 0));
  rgb(cv::Rect(540, 0, 100, 480)).setTo(cv::Scalar(255, 255, 255));
  const auto dict_ptr = uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50);
  const auto &dict = *dict_ptr;
  auto put = [&](int id, cv::Point at, cv::Scalar ink, cv::Scalar paper) {
    cv::Mat bits;
    uwar::detect::cvaruco::draw_marker(dict, id, 120, bits, 1);
    cv::Mat card(180, 180, CV_32FC3, paper);
    for (int r = 0; r < 120; r++)
      for (int c = 0; c < 120; c++)
        card.at<cv::Vec3f>(30 + r, 30 + c) = bits.at<uint8_t>(r, c) ? cv::Vec3f(paper[0], paper[1], paper[2])
                                                                     : cv::Vec3f(ink[0], ink[1], ink[2]);
    card.copyTo(rgb(cv::Rect(at, card.size())));
  };
  put(3, cv::Point(120, 150), cv::Scalar(12, 40, 50), cv::Scalar(20, 140, 160));
  put(9, cv::Point(340, 150), cv::Scalar(13, 90, 105), cv::Scalar(21, 90, 105));
  cv::GaussianBlur(rgb, rgb, cv::Size(), 1.0);
  cv::Mat n(rgb.size(), CV_32FC3);
  cv::RNG rng(3);
  rng.fill(n, cv::RNG::NORMAL, 0.0, 0.7);
  rgb += n;
  cv::Mat rgb8, bgr;
  rgb.convertTo(rgb8, CV_8UC3);
  cv::cvtColor(rgb8, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

const char *kUwaruco = "uwaruco dictionary=DICT_6X6_50";

// The bytes of a buffer's frame (its planes as mapped, strides included).
std::vector<uint8_t> bytes_of(GstBuffer *b) {
  GstMapInfo m;
  if (!gst_buffer_map(b, &m, GST_MAP_READ)) return {};
  std::vector<uint8_t> v(m.data, m.data + m.size);
  gst_buffer_unmap(b, &m);
  return v;
}

}  // namespace

// The premise, checked: every luma arm (and the colour WB, by the whole frame) finds id 3 and
// misses id 9, which uwmbwb reveals; then uwauto at its defaults finds id 9 on I420 (the
// decoders' format, through the RGB round trip) and on packed RGB, and settles on mbwb
// (arucodetect behind it: one-frame probes).
TEST(UwAuto, AColourFrameWhoseMarkerOnlyMbuwwbRevealsIsFoundThroughUwauto) {
  const cv::Mat frame = red_only_marker_frame();
  for (const char *arm : {"none", "clahe2", "clahe4", "deblur1", "deblur4", "stretch", "mbstretch", "wb", "mbwb"}) {
    uwtest::RunResult r = uwtest::run_on_image(frame, "I420",
        std::string("uwauto arms=") + arm + " initial=" + arm + " ! " + kDetector, 3);
    ASSERT_EQ(r.error, "") << arm;
    const int a = markers_with_id(r.buffers.back(), 3), b = markers_with_id(r.buffers.back(), 9);
    std::printf("  %-10s alone: id 3 %d, id 9 %d\n", arm, a, b);
    EXPECT_EQ(a, 1) << arm << " must find the plain marker";
    if (std::string(arm) == "mbwb") EXPECT_EQ(b, 1) << "MBUWWB must reveal the red-only marker";
    else EXPECT_EQ(b, 0) << arm << " reveals the red-only marker too: the frame does not test the colour arm";
  }
  uwtest::RunResult fixed = uwtest::run_on_image(frame, "I420", std::string("uwmbwb ! ") + kDetector, 3);
  ASSERT_EQ(fixed.error, "");
  EXPECT_EQ(markers_with_id(fixed.buffers.back(), 9), 1) << "the fixed uwmbwb reveals it";
  struct Case {
    const char *format, *detector;
    int frames;
  };
  for (const Case &k : {Case{"I420", kDetector, 240}, Case{"RGB", kDetector, 240}}) {
    const char *format = k.format;
    const int kFrames = k.frames;
    uwtest::RunResult r = uwtest::run_on_image(frame, format,
        std::string("uwauto post-messages=true ! ") + k.detector, kFrames);
    ASSERT_EQ(r.error, "") << format;
    ASSERT_EQ(r.buffers.size(), (size_t) kFrames);
    int first = -1, found_last30 = 0;
    for (size_t i = 0; i < r.buffers.size(); i++) {
      const int n = markers_with_id(r.buffers[i], 9);
      if (n && first < 0) first = (int) i;
      if ((int) i >= kFrames - 30) found_last30 += n;
    }
    std::string incumbent;
    for (GstStructure *s : r.messages)
      if (gst_structure_has_name(s, "uw-auto")) incumbent = gst_structure_get_string(s, "incumbent");
    std::printf("  %s: id 9 first found on frame %d, then on %d of the last 30; incumbent %s\n", format, first,
                found_last30, incumbent.c_str());
    EXPECT_GE(first, 0) << format;
    EXPECT_GE(found_last30, 22) << format << ": uwauto must settle on mbwb";
    EXPECT_EQ(incumbent, "mbwb") << format;
  }
}

// uwauto's colour arms are the colour elements: arms=wb gives uwwb 3/97's frame and arms=mbwb
// uwmbwb's (the markers of the last report) byte for byte, on I420, NV12, RGB, BGRx, GRAY8 and
// Y444 (GstVideoConverter's path). The frame without its black and white bands, so that the
// whole frame's stretch changes it.
TEST(UwAuto, ItsColourArmsGiveTheColourElementsFramesByteForByte) {
  const cv::Mat frame = red_only_marker_frame()(cv::Rect(100, 0, 440, 480)).clone();
  for (const char *format : {"I420", "NV12", "RGB", "BGRx", "GRAY8", "Y444"}) {
    for (const auto &[arm, element] : std::vector<std::pair<std::string, std::string>>{
             {"wb", "uwwb black-percentile=3 white-percentile=97"}, {"mbwb", "uwmbwb"}}) {
      uwtest::RunResult a = uwtest::run_on_image(frame, format, "uwauto arms=" + arm + " ! " + kUwaruco, 3);
      uwtest::RunResult b = uwtest::run_on_image(frame, format, element + " ! " + kUwaruco, 3);
      uwtest::RunResult none = uwtest::run_on_image(frame, format, std::string(kUwaruco), 3);
      ASSERT_EQ(a.error, "") << format << " " << arm;
      ASSERT_EQ(b.error, "") << format << " " << element;
      ASSERT_EQ(a.buffers.size(), 3u);
      ASSERT_EQ(b.buffers.size(), 3u);
      for (int i = 0; i < 3; i++)
        EXPECT_TRUE(bytes_of(a.buffers[i]) == bytes_of(b.buffers[i])) << format << " " << arm << " frame " << i;
      EXPECT_FALSE(bytes_of(a.buffers[2]) == bytes_of(none.buffers[2])) << format << " " << arm << " changed nothing";
    }
  }
}

// ---- The detectors' retry of rejected candidates on a locally normalised patch (ud::RejectedRetry).

namespace {

// A 640x480 grey frame, bright on the left and dark on the right (so that neither a global
// stretch nor the detectors' absolute thresholds fit the marker), with one DICT_6X6_50 marker
// (id 7, 150 px, its quiet zone the paper) of ink `ink` on paper `paper` in the middle; a
// Gaussian blur and sensor noise (fixed seed).
cv::Mat faint_marker(int ink, int paper, double noise, double blur, int id = 7, double ramp = 0) {
  cv::Mat f(480, 640, CV_32FC1, cv::Scalar(paper));
  cv::Mat bits;
  uwar::detect::cvaruco::draw_marker(*uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50), id, 150, bits, 1);
  cv::Mat m;
  bits.convertTo(m, CV_32FC1, (paper - ink) / 255.0, ink);
  m.copyTo(f(cv::Rect(245, 165, 150, 150)));
  // Light falling off across the marker (a caustic's or a torch's edge): x1 at its left edge,
  // x(1 - ramp) at its right, over the whole card.
  if (ramp > 0)
    for (int x = 200; x < 440; x++) f.col(x) *= 1.0 - ramp * std::clamp((x - 245) / 150.0, 0.0, 1.0);
  f(cv::Rect(0, 0, 120, 480)).setTo(240);
  f(cv::Rect(520, 0, 120, 480)).setTo(15);
  if (blur > 0) cv::GaussianBlur(f, f, cv::Size(), blur);
  cv::Mat n(f.size(), CV_32FC1);
  cv::RNG rng(1);
  rng.fill(n, cv::RNG::NORMAL, 0.0, noise);
  f += n;
  cv::Mat g;
  f.convertTo(g, CV_8UC1);
  return g;
}

}  // namespace

// The truth of faint_marker's marker: its corners, TL TR BR BL, pixel centres.
uwar::Quad faint_marker_corners() {
  return {cv::Point2f(244.5f, 164.5f), cv::Point2f(394.5f, 164.5f), cv::Point2f(394.5f, 314.5f),
          cv::Point2f(244.5f, 314.5f)};
}

double max_corner_error(const uwar::Quad &a, const uwar::Quad &b) {
  double e = 0;
  for (int k = 0; k < 4; k++) e = std::max(e, (double) cv::norm(a[k] - b[k]));
  return e;
}

// The marker in a light gradient (its right edge at half the light of its left: a caustic's or a
// torch's edge): the adaptive threshold finds its outline, the decoder's one Otsu split over the
// quad cannot read its cells; on the patch stretched by its region's histogram with the gradient
// removed it decodes. Both detectors that report rejected candidates.
TEST(RejectedRetry, AMarkerInALightGradientIsDecodedOnlyOnTheNormalisedPatch) {
  auto dict = uwar::detect::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50);
  const cv::Mat g = faint_marker(110, 160, 1.0, 1.0, 7, 0.5);
  ud::UwArucoDetector uw(dict, ud::UwArucoParams{});
  ud::ArucoDetector cvd(dict, cv::aruco::DetectorParameters());
  for (ud::MarkerDetector *det : {(ud::MarkerDetector *) &uw, (ud::MarkerDetector *) &cvd}) {
    const char *name = det == &uw ? "uwaruco" : "aruco";
    uwar::Markers m;
    det->detect(g, m);
    ASSERT_TRUE(m.empty()) << name << " reads the marker without the retry: the frame tests nothing";
    ASSERT_FALSE(det->rejected().empty()) << name << " found no candidate: nothing to retry";
    ud::RejectedRetry retry(ud::Codebook::resolve("DICT_6X6_50", ""));
    std::vector<uwar::Quad> left;
    EXPECT_EQ(retry.retry(g, det->rejected(), m, &left), 1) << name;
    ASSERT_EQ(m.size(), 1u) << name;
    EXPECT_EQ(m[0].id, 7) << name;
    EXPECT_TRUE(m[0].flags & uwar::kMarkerRecovered) << name;
    EXPECT_LT(max_corner_error(m[0].corners, faint_marker_corners()), 3.0) << name;
    // The decoded quad (and the cells' quads inside it) are no longer rejected.
    EXPECT_LT(left.size(), det->rejected().size()) << name;
    for (const uwar::Quad &q : left) {
      const cv::Point2f c = (q[0] + q[1] + q[2] + q[3]) * 0.25f;
      EXPECT_LT(cv::pointPolygonTest(std::vector<cv::Point2f>(m[0].corners.begin(), m[0].corners.end()), c, false), 0)
          << name << ": a quad on the decoded marker is still reported rejected";
    }
    // Plain decoding of the same quads (no stretch, no gradient removal) reads nothing.
    ud::RejectedRetryParams plain;
    plain.min_range = 256;  // no region is stretched
    uwar::Markers none;
    ud::RejectedRetry off(ud::Codebook::resolve("DICT_6X6_50", ""), plain);
    EXPECT_EQ(off.retry(g, det->rejected(), none), 0) << name;
  }
}

// A rejected candidate's corners are its contour's (uwaruco's from its half-size search, 2 px a
// step at 1080p): the retried marker's corners are snapped to the image, not kept as they came
// (on the still underwater scenes its false detections were true ids more than 5 px off).
TEST(RejectedRetry, ARetriedMarkersCornersAreSnappedToTheImage) {
  const cv::Mat g = faint_marker(110, 160, 1.0, 1.0, 7, 0.5);
  const uwar::Quad truth = faint_marker_corners();
  // Each corner 3 px off, in a different direction (contour corners cut or overshoot).
  const cv::Point2f off[4] = {{3.f, -1.f}, {-2.f, 2.5f}, {2.f, 2.f}, {-3.f, -2.f}};
  uwar::Quad loose;
  for (int k = 0; k < 4; k++) loose[k] = truth[k] + off[k];
  ASSERT_GT(max_corner_error(loose, truth), 3.0);
  ud::RejectedRetryParams unrefined;
  unrefined.refine = false;
  uwar::Markers as_given;
  ud::RejectedRetry plain(ud::Codebook::resolve("DICT_6X6_50", ""), unrefined);
  ASSERT_EQ(plain.retry(g, {loose}, as_given), 1) << "the loose quad does not decode: the frame tests nothing";
  EXPECT_GT(max_corner_error(as_given[0].corners, truth), 3.0) << "unrefined corners are the quad's";
  uwar::Markers m;
  ud::RejectedRetry retry(ud::Codebook::resolve("DICT_6X6_50", ""));
  ASSERT_EQ(retry.retry(g, {loose}, m), 1);
  EXPECT_EQ(m[0].id, 7);
  EXPECT_LT(max_corner_error(m[0].corners, truth), 1.0);
}

namespace {

// Marker 7 (DICT_6X6_50, 150 px at (245, 165), the ink 6 % of the paper's light) on the dim side
// of a torch spot: the light falls off as a Gaussian from (215, 135), from about 130 grey levels
// of paper at the marker's top-left corner to 8 at the opposite one. Float, not yet blurred.
cv::Mat torch_lit_marker() {
  cv::Mat f(480, 640, CV_32FC1, cv::Scalar(1.0));
  cv::Mat bits;
  ud::cvaruco::draw_marker(*ud::cvaruco::predefined_dictionary(cv::aruco::DICT_6X6_50), 7, 150, bits, 1);
  cv::Mat m;
  bits.convertTo(m, CV_32FC1, (1.0 - 0.06) / 255.0, 0.06);
  m.copyTo(f(cv::Rect(245, 165, 150, 150)));
  for (int y = 0; y < f.rows; y++)
    for (int x = 0; x < f.cols; x++) {
      const double dx = x - 215, dy = y - 135;
      f.at<float>(y, x) = (float) (f.at<float>(y, x) * (8 + 160 * std::exp(-(dx * dx + dy * dy) / (2 * 60.0 * 60.0))));
    }
  return f;
}

}  // namespace

// A marker on the dim side of a diver's torch spot (the still scenes' env3 board): the light
// falls off as a Gaussian from the spot's centre beyond the marker's top-left corner, from
// about 130 grey levels of paper there to 8 at the opposite corner, far from a linear ramp;
// the ink is 6 % of the paper's light everywhere. Neither the plain nor the linear-gradient
// decode reads it; the torch's shading model (multiplicative, quadratic in the log) does, and
// the stretch's percentiles (the spot's bright pixels) do not matter to its relative margin.
TEST(RejectedRetry, AMarkerOnATorchSpotsDimSideIsDecodedWithTheShadingModel) {
  cv::Mat f = torch_lit_marker();
  cv::GaussianBlur(f, f, cv::Size(), 1.0);
  cv::Mat n(f.size(), CV_32FC1);
  cv::RNG rng(5);
  rng.fill(n, cv::RNG::NORMAL, 0.0, 0.7);
  f += n;
  cv::Mat g;
  f.convertTo(g, CV_8UC1);
  const uwar::Quad truth = faint_marker_corners();
  ud::RejectedRetryParams linear;
  linear.shading_fallback = false;
  uwar::Markers without;
  ud::RejectedRetry old_retry(ud::Codebook::resolve("DICT_6X6_50", ""), linear);
  EXPECT_EQ(old_retry.retry(g, {truth}, without), 0) << "the linear gradient reads it: the frame tests nothing";
  uwar::Markers with;
  ud::RejectedRetry retry(ud::Codebook::resolve("DICT_6X6_50", ""));
  ASSERT_EQ(retry.retry(g, {truth}, with), 1);
  EXPECT_EQ(with[0].id, 7);
  EXPECT_EQ(with[0].hamming, 0);
  EXPECT_LT(max_corner_error(with[0].corners, truth), 2.0);
  // The shading model on a region with no marker reads nothing: the underwater photos' quads
  // are in AddsNoFalseMarkerOnTheSharedPhotos; here the same quad on the lit paper alone.
  cv::Mat blank = g.clone();
  blank(cv::Rect(240, 160, 160, 160)).setTo(60);
  cv::GaussianBlur(blank, blank, cv::Size(), 1.0);
  uwar::Markers none;
  EXPECT_EQ(retry.retry(blank, {truth}, none), 0);
}

// The retry's shading model reads the samples its linear read took instead of sampling the quad
// again (most of a read's time): the same marker, corners, margin and bits as a fresh decode, on
// the torch-lit marker above and on quads off it; nothing from samples of another quad.
TEST(QuadDecoder, ASecondLightModelOnTheFirstReadsSamplesDecodesAsAFreshRead) {
  const cv::Mat f = torch_lit_marker();
  cv::Mat g;
  f.convertTo(g, CV_8UC1);
  const auto book = ud::Codebook::resolve("DICT_6X6_50", "");
  ud::RejectedRetryParams rp;
  ud::QuadDecodeParams sp = rp.decode;
  sp.shading = true;
  sp.min_margin = rp.shading_min_margin;
  sp.min_relative_margin = rp.shading_min_relative_margin;
  ud::QuadDecoder linear(book, rp.decode), fresh(book, sp), reuse(book, sp);
  linear.keep_samples(true);
  const uwar::Quad truth = faint_marker_corners();
  int same = 0, decoded = 0;
  for (int dx = -6; dx <= 6; dx += 3)
    for (int dy = -6; dy <= 6; dy += 3) {
      uwar::Quad q = truth;
      for (auto &p : q) p += cv::Point2f((float) dx, (float) dy * 0.5f);
      uwar::Marker a, b;
      linear.decode(g, q, a);
      const bool ok_fresh = fresh.decode(g, q, a);
      const bool ok_reuse = reuse.decode_from(linear, q, b);
      ASSERT_EQ(ok_fresh, ok_reuse) << dx << "," << dy;
      if (!ok_fresh) continue;
      decoded++;
      same += a.id == b.id && a.hamming == b.hamming && a.confidence == b.confidence && a.corners == b.corners;
    }
  EXPECT_GE(decoded, 1) << "the shading model reads none of the quads: the frame tests nothing";
  EXPECT_EQ(same, decoded);
  // Samples of another quad are not used.
  uwar::Quad other = truth;
  for (auto &p : other) p += cv::Point2f(40.f, 0.f);
  uwar::Marker a;
  linear.decode(g, other, a);
  EXPECT_FALSE(reuse.decode_from(linear, truth, a));
}

namespace {

// Every marker the detector reports on the image, with and without the retry of its rejected
// candidates (the detector reset before each).
void detect_with_retry(ud::MarkerDetector &det, const cv::Mat &g, const std::string &dict,
                       uwar::Markers &without, uwar::Markers &with) {
  det.reset();
  det.detect(g, without);
  with = without;
  ud::RejectedRetry retry(ud::Codebook::resolve(dict, ""));
  retry.retry(g, det.rejected(), with);
}

}  // namespace

// Precision: the retry adds no marker on the real photos of ../shared/data: none on the 30
// underwater photos (no marker in them), none on the ArUco tutorial photos that is not one of
// their true markers (DICT_6X6_250, and DICT_6X6_50 where only ids 40 and 23 are), none on
// the AprilTag photos (tag36h11: no ArUco marker).

TEST(RejectedRetry, AddsNoFalseMarkerOnTheSharedPhotos) {
  UW_REQUIRE_DATA();
  struct Case {
    std::string image, dict;
    std::vector<int> ids;  // the true ids; empty: no marker of that dictionary
  };
  std::vector<Case> cases;
  for (const char *sub : {"underwater/suim", "underwater/euvp", "markers/apriltag"}) {
    DIR *d = opendir(uwtest::data_path(sub).c_str());
    ASSERT_NE(d, nullptr);
    while (dirent *e = readdir(d)) {
      const std::string n = e->d_name;
      if (n.size() > 4 && (n.substr(n.size() - 4) == ".jpg" || n.substr(n.size() - 4) == ".png"))
        cases.push_back({std::string(sub) + "/" + n, "DICT_6X6_50", {}});
    }
    closedir(d);
  }
  cases.push_back({"markers/opencv/singlemarkersoriginal.jpg", "DICT_6X6_50", {40, 23}});
  cases.push_back({"markers/opencv/singlemarkersoriginal.jpg", "DICT_6X6_250", {}});  // ids from the truth
  cases.push_back({"markers/opencv/choriginal.jpg", "DICT_6X6_250", {}});
  {
    cv::FileStorage fs(uwtest::data_path("markers/opencv/ground_truth.json"), cv::FileStorage::READ);
    for (Case &c : cases)
      if (c.dict == "DICT_6X6_250")
        for (const auto &m : fs[c.image.substr(c.image.rfind('/') + 1)]["markers"]) c.ids.push_back((int) m["id"]);
  }
  ASSERT_GE(cases.size(), 35u);
  int retried = 0;
  for (const Case &c : cases) {
    cv::Mat g;
    cv::cvtColor(uwtest::load_bgr(c.image), g, cv::COLOR_BGR2GRAY);
    auto dict = ud::resolve_aruco_dictionary(c.dict, "", nullptr);
    ud::UwArucoDetector uw(dict, ud::UwArucoParams{});
    ud::ArucoDetector cvd(dict, cv::aruco::DetectorParameters());
    for (ud::MarkerDetector *det : {(ud::MarkerDetector *) &uw, (ud::MarkerDetector *) &cvd}) {
      uwar::Markers without, with;
      detect_with_retry(*det, g, c.dict, without, with);
      retried += (int) det->rejected().size();
      for (size_t i = without.size(); i < with.size(); i++)
        EXPECT_NE(std::find(c.ids.begin(), c.ids.end(), with[i].id), c.ids.end())
            << (det == &uw ? "uwaruco" : "aruco") << " + retry: false marker id " << with[i].id << " on " << c.image
            << " (" << c.dict << ")";
    }
  }
  std::printf("  %zu images, %d rejected candidates retried\n", cases.size(), retried);
  EXPECT_GT(retried, 100) << "too few candidates retried for the test to mean anything";
}

// The element's side: retry-rejected on uwaruco (default on) and arucodetect (default off,
// OpenCV's detector as the chapter ran it) finds the marker in the light gradient, off does not.
TEST(RetryRejected, AMarkerInALightGradientIsFoundWithTheOptionAndNotWithout) {
  cv::Mat bgr;
  cv::cvtColor(faint_marker(110, 160, 1.0, 1.0, 7, 0.5), bgr, cv::COLOR_GRAY2BGR);
  for (const char *det : {"uwaruco", "arucodetect", "aruco3detect"}) {
    for (const char *setting : {"", " retry-rejected=true", " retry-rejected=false"}) {
      uwtest::RunResult r = uwtest::run_on_image(bgr, "GRAY8", std::string(det) + " dictionary=DICT_6X6_50" + setting, 1);
      ASSERT_EQ(r.error, "") << det << setting;
      ASSERT_EQ(r.buffers.size(), 1u);
      const bool on = std::string(setting) == " retry-rejected=true" ||
                      (std::string(setting).empty() && std::string(det) == "uwaruco");
      const auto found = uwtest::markers_of(r.buffers[0]);
      if (std::string(det) == "aruco3detect" && on && found.empty()) {
        // ARUco3 searches a downscaled image: its candidates may miss the faint outline.
        std::printf("  aruco3detect: no candidate on the outline (nothing to retry)\n");
        continue;
      }
      EXPECT_EQ(found.size(), on ? 1u : 0u) << det << setting;
      if (on && !found.empty()) {
        EXPECT_EQ(found[0].id, 7) << det << setting;
      }
    }
  }
}

// Precision on uwscenesrc's clutter (the sea floor, fish, the diver's glove, marine snow, in
// every environment): the retry adds no marker the truth does not hold.
TEST(RetryRejected, AddsNoFalseMarkerOnSceneClutter) {
  for (const char *env : {"env1", "env2", "env3", "env4"}) {
    double false_markers[2] = {0, 0}, found[2] = {0, 0};
    for (int on = 0; on < 2; on++) {
      uwtest::RunResult r = uwtest::run_launch(
          std::string("uwscenesrc environment=") + env + " num-buffers=12 fish=3 hand=true seed=5 path=handheld path-duration=2 ! "
          "video/x-raw,width=960,height=540 ! uwaruco retry-rejected=" + (on ? "true" : "false") +
          " ! uwcountsink name=count");
      ASSERT_EQ(r.error, "") << env;
      for (GstStructure *s : r.messages)
        if (gst_structure_has_name(s, "uw-summary")) {
          guint64 n = 0;
          double precision = 1;
          gst_structure_get_uint64(s, "markers-found", &n);
          gst_structure_get_double(s, "precision", &precision);
          found[on] = (double) n;
          false_markers[on] = std::round(n * (1.0 - precision));
        }
    }
    std::printf("  %s: %.0f markers found (%.0f false) without the retry, %.0f (%.0f false) with it\n", env,
                found[0], false_markers[0], found[1], false_markers[1]);
    EXPECT_LE(false_markers[1], false_markers[0]) << env;
  }
}
