// ./uwar bench detectors: every detector element fed from appsrc, side by side with the
// libraries called directly (no GStreamer), on the same decoded frames of the synthetic
// environments, scored against their truth. A benchmark, not a test.
//
// usage: bench_detectors [--frames N] [--repeats R] [--json FILE] VIDEO[,TRUTH] ...
// Each VIDEO is decoded once (decodebin → I420) into memory; TRUTH is uwscenesrc's JSON
// lines (default: VIDEO with its extension replaced by .truth.jsonl).
// Time is the CPU time of the thread doing the work (CLOCK_THREAD_CPUTIME_ID): around each
// direct call, and between the element's sink and src pad probes, so both sides count
// the same thing and other load on a shared machine does not.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <apriltag/apriltag.h>
#include <gst/app/gstappsink.h>
#include <gst/app/gstappsrc.h>
#include <gst/gst.h>
#include <gst/video/video.h>
#include <opencv2/core.hpp>

#include "pin_cpu.hpp"
#include "thread_time.hpp"
#include "uwar/detect/opencv_aruco.hpp"
#include "uwar/io/files.hpp"
#include "uwar/detect/apriltag_detector.hpp"
#include "uwar/detect/aruco_detector.hpp"
#include "uwar/detect/dictionary.hpp"
#include "uwar/score/match.hpp"
#include "uwar/detect/uwaruco_detector.hpp"
#include "uwar/uwarmeta.h"

namespace {

const char *kFamily = "DICT_6X6_50";
// Truth markers at least this visible count as misses when not found; less visible ones
// (cut by the frame edge, hidden by snow) are neither required nor false when found.
constexpr float kVisible = 0.95f;

struct Frame {
  GstBuffer *buffer;  // I420, as decoded
  cv::Mat y;          // view of its luma plane (mapped for the whole run)
  GstMapInfo map;
  std::vector<uwar::score::Quad> truth;
  std::vector<float> visible;
};

struct Clip {
  std::string name;
  GstVideoInfo info;
  std::vector<Frame> frames;
};

// ------------------------------------------------------------------ input

std::vector<std::string> read_lines(const std::string &path) {
  std::vector<std::string> lines;
  std::ifstream in(path);
  for (std::string l; std::getline(in, l);)
    if (!l.empty()) lines.push_back(l);
  return lines;
}

void parse_truth(const std::string &line, Frame &f) {
  cv::FileStorage fs(line, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_JSON);
  for (const auto &m : fs["markers"]) {
    uwar::score::Quad q;
    q.family = kFamily;  // the synthetic environments use the chapter's dictionary
    q.id = (int) m["id"];
    int k = 0;
    for (const auto &c : m["corners"]) {
      q.corners[k++] = (float) (double) c[0];
      q.corners[k++] = (float) (double) c[1];
    }
    f.truth.push_back(q);
    f.visible.push_back((float) (double) m["visible"]);
  }
}

bool load_clip(const std::string &video, const std::string &truth_path, int max_frames, Clip &clip) {
  const std::string desc = "filesrc location=\"" + video + "\" ! decodebin ! videoconvert ! "
                           "video/x-raw,format=I420 ! appsink name=sink sync=false";
  GError *err = nullptr;
  GstElement *p = gst_parse_launch(desc.c_str(), &err);
  if (!p) {
    fprintf(stderr, "bench: %s: %s\n", video.c_str(), err->message);
    return false;
  }
  GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "sink");
  gst_element_set_state(p, GST_STATE_PLAYING);
  const auto lines = read_lines(truth_path);
  while ((int) clip.frames.size() < max_frames) {
    GstSample *s = gst_app_sink_pull_sample(GST_APP_SINK(sink));
    if (!s) break;
    if (clip.frames.empty()) gst_video_info_from_caps(&clip.info, gst_sample_get_caps(s));
    Frame f;
    f.buffer = gst_buffer_ref(gst_sample_get_buffer(s));
    gst_sample_unref(s);
    GstVideoMeta *vm = gst_buffer_get_video_meta(f.buffer);
    const int stride = vm ? vm->stride[0] : GST_VIDEO_INFO_PLANE_STRIDE(&clip.info, 0);
    const gsize offset = vm ? vm->offset[0] : GST_VIDEO_INFO_PLANE_OFFSET(&clip.info, 0);
    gst_buffer_map(f.buffer, &f.map, GST_MAP_READ);
    f.y = cv::Mat(GST_VIDEO_INFO_HEIGHT(&clip.info), GST_VIDEO_INFO_WIDTH(&clip.info), CV_8UC1,
                  f.map.data + offset, stride);
    if (clip.frames.size() < lines.size()) parse_truth(lines[clip.frames.size()], f);
    clip.frames.push_back(f);
  }
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(sink);
  gst_object_unref(p);
  clip.name = video.substr(video.find_last_of('/') + 1);
  if (lines.empty()) fprintf(stderr, "bench: %s: no truth file %s\n", video.c_str(), truth_path.c_str());
  return !clip.frames.empty();
}

// ------------------------------------------------------------------ scoring

struct Score {
  size_t tp = 0, fp = 0, misses = 0, found = 0;
  void add(const Frame &f, const std::vector<uwar::score::Quad> &det) {
    uwar::score::FrameMatch m;
    uwar::score::match_frame(f.truth, det, 5.0, m);
    found += det.size();
    for (size_t i = 0; i < f.truth.size(); ++i) {
      if (m.truth_to_detection[i] >= 0) ++tp;
      else if (f.visible[i] >= kVisible) ++misses;
    }
    for (size_t d = 0; d < det.size(); ++d)
      if (m.detection_to_truth[d] < 0) {
        // Unmatched: false unless it lies on a truth marker that was only partly visible.
        bool dont_care = false;
        for (size_t i = 0; i < f.truth.size(); ++i)
          if (f.visible[i] < kVisible && f.truth[i].id == det[d].id) dont_care = true;
        if (!dont_care) ++fp;
      }
  }
  double recall() const { return tp + misses ? double(tp) / (tp + misses) : 0; }
  double precision() const { return tp + fp ? double(tp) / (tp + fp) : 1; }
};

std::vector<uwar::score::Quad> quads_of(const uwar::Markers &ms) {
  std::vector<uwar::score::Quad> out;
  for (const auto &m : ms) {
    uwar::score::Quad q;
    q.family = kFamily;
    q.id = m.id;
    for (int k = 0; k < 4; ++k) {
      q.corners[2 * k] = m.corners[k].x;
      q.corners[2 * k + 1] = m.corners[k].y;
    }
    out.push_back(q);
  }
  return out;
}

// ------------------------------------------------------------------ runners

struct Result {
  std::string clip, name, kind;
  std::vector<double> ms;  // per repeat: mean ms per frame
  Score score;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

// A direct library call per frame, on a thread of its own like an application's worker.
Result run_direct_here(const Clip &clip, const std::string &name,
                       const std::function<void(const cv::Mat &, uwar::Markers &)> &detect, int repeats);
Result run_direct(const Clip &clip, const std::string &name,
                  const std::function<void(const cv::Mat &, uwar::Markers &)> &detect, int repeats) {
  Result r;
  std::thread t([&] { r = run_direct_here(clip, name, detect, repeats); });
  t.join();
  return r;
}

Result run_direct_here(const Clip &clip, const std::string &name,
                       const std::function<void(const cv::Mat &, uwar::Markers &)> &detect, int repeats) {
  Result r{clip.name, name, "library", {}, {}};
  uwar::Markers out;
  for (int rep = 0; rep < repeats; ++rep) {
    Score s;
    double ms = 0;
    for (const Frame &f : clip.frames) {
      const double t0 = thread_ms();
      detect(f.y, out);
      ms += thread_ms() - t0;
      if (rep == 0) s.add(f, quads_of(out));
    }
    r.ms.push_back(ms / clip.frames.size());
    if (rep == 0) r.score = s;
  }
  return r;
}

struct ProbeState {
  const Clip *clip;
  size_t index = 0;
  Score score;
  bool scoring = false;
  double entered = 0, ms = 0;  // thread CPU time at the element's sink pad; sum to its src pad
};

GstPadProbeReturn on_enter(GstPad *, GstPadProbeInfo *, gpointer data) {
  static_cast<ProbeState *>(data)->entered = thread_ms();
  return GST_PAD_PROBE_OK;
}

GstPadProbeReturn on_leave(GstPad *, GstPadProbeInfo *, gpointer data) {
  auto *st = static_cast<ProbeState *>(data);
  st->ms += thread_ms() - st->entered;
  return GST_PAD_PROBE_OK;
}

GstPadProbeReturn on_buffer(GstPad *, GstPadProbeInfo *info, gpointer data) {
  auto *st = static_cast<ProbeState *>(data);
  if (st->scoring && st->index < st->clip->frames.size()) {
    std::vector<uwar::score::Quad> det;
    if (UwMarkerMeta *m = uw_buffer_get_marker_meta(GST_PAD_PROBE_INFO_BUFFER(info), nullptr))
      for (guint i = 0; i < m->markers->len; ++i) {
        const UwMarker *mk = &g_array_index(m->markers, UwMarker, i);
        uwar::score::Quad q;
        q.family = kFamily;
        q.id = mk->id;
        std::copy(mk->corners, mk->corners + 8, q.corners);
        det.push_back(q);
      }
    st->score.add(st->clip->frames[st->index], det);
  }
  ++st->index;
  return GST_PAD_PROBE_OK;
}

// The element between appsrc and fakesink: wall time from the first push to EOS.
Result run_element(const Clip &clip, const std::string &element, int repeats) {
  Result r{clip.name, element, "element", {}, {}};
  for (int rep = 0; rep < repeats; ++rep) {
    const std::string desc = "appsrc name=src format=time ! " + element + " name=det qos=false ! fakesink name=sink sync=false async=false";
    GError *err = nullptr;
    GstElement *p = gst_parse_launch(desc.c_str(), &err);
    if (!p || err) {
      fprintf(stderr, "bench: %s: %s\n", element.c_str(), err ? err->message : "?");
      return r;
    }
    GstElement *src = gst_bin_get_by_name(GST_BIN(p), "src");
    GstElement *sink = gst_bin_get_by_name(GST_BIN(p), "sink");
    GstCaps *caps = gst_video_info_to_caps(&clip.info);
    g_object_set(src, "caps", caps, "max-bytes", (guint64) 0, "block", FALSE, NULL);
    gst_caps_unref(caps);
    ProbeState st{&clip, 0, {}, rep == 0};
    GstPad *pad = gst_element_get_static_pad(sink, "sink");
    gst_pad_add_probe(pad, GST_PAD_PROBE_TYPE_BUFFER, on_buffer, &st, nullptr);
    gst_object_unref(pad);
    // The element's whole chain (base class, map, detection, metas, message), timed on
    // its streaming thread between its two pads.
    GstElement *det = gst_bin_get_by_name(GST_BIN(p), "det");
    GstPad *in = gst_element_get_static_pad(det, "sink"), *outp = gst_element_get_static_pad(det, "src");
    gst_pad_add_probe(in, GST_PAD_PROBE_TYPE_BUFFER, on_enter, &st, nullptr);
    gst_pad_add_probe(outp, GST_PAD_PROBE_TYPE_BUFFER, on_leave, &st, nullptr);
    gst_object_unref(in);
    gst_object_unref(outp);
    gst_object_unref(det);
    // PAUSED starts the element (its set-up is not timed); the sink does not wait for a
    // preroll buffer (async=false), so the frames can be queued and timed from here.
    gst_element_set_state(p, GST_STATE_PAUSED);
    gst_element_get_state(p, nullptr, nullptr, GST_CLOCK_TIME_NONE);
    GstClockTime pts = 0;
    for (const Frame &f : clip.frames) {
      GstBuffer *b = gst_buffer_copy(f.buffer);  // shallow: shares the memory
      GST_BUFFER_PTS(b) = pts;
      GST_BUFFER_DURATION(b) = GST_SECOND / 30;
      pts += GST_SECOND / 30;
      gst_app_src_push_buffer(GST_APP_SRC(src), b);
    }
    gst_app_src_end_of_stream(GST_APP_SRC(src));
    gst_element_set_state(p, GST_STATE_PLAYING);
    GstBus *bus = gst_element_get_bus(p);
    GstMessage *msg = gst_bus_timed_pop_filtered(bus, GST_CLOCK_TIME_NONE,
                                                 (GstMessageType) (GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
    if (GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) {
      GError *e = nullptr;
      gst_message_parse_error(msg, &e, nullptr);
      fprintf(stderr, "bench: %s: %s\n", element.c_str(), e->message);
      g_error_free(e);
    }
    gst_message_unref(msg);
    gst_object_unref(bus);
    gst_element_set_state(p, GST_STATE_NULL);
    gst_object_unref(src);
    gst_object_unref(sink);
    gst_object_unref(p);
    r.ms.push_back(st.ms / clip.frames.size());
    if (rep == 0) r.score = st.score;
  }
  return r;
}

}  // namespace

int main(int argc, char **argv) {
  // Every thread of the run (the direct calls' workers and the elements' streaming threads
  // inherit it) on one core: an element and its library then never differ by the core they
  // landed on (its cache, its clock, the other core's load).
  pin_to_one_cpu();
  gst_init(&argc, &argv);
  // One thread for every side: the comparison is of the work, not of OpenCV's pool.
  cv::setNumThreads(1);
  int max_frames = 150, repeats = 3;
  std::string json_path;
  std::vector<std::pair<std::string, std::string>> inputs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--frames" && i + 1 < argc) max_frames = std::stoi(argv[++i]);
    else if (a == "--repeats" && i + 1 < argc) repeats = std::stoi(argv[++i]);
    else if (a == "--json" && i + 1 < argc) json_path = argv[++i];
    else {
      const auto comma = a.find(',');
      std::string video = a.substr(0, comma), truth;
      if (comma != std::string::npos) truth = a.substr(comma + 1);
      else truth = video.substr(0, video.find_last_of('.')) + ".truth.jsonl";
      inputs.emplace_back(video, truth);
    }
  }
  if (inputs.empty()) {
    fprintf(stderr, "usage: %s [--frames N] [--repeats R] [--json FILE] VIDEO[,TRUTH]...\n", argv[0]);
    return 2;
  }
  // Peers, with the settings a user calling the libraries would pick.
  auto dict = uwar::detect::aruco_dictionary(kFamily);
  uwar::detect::cvaruco::Detector classic(dict, cv::aruco::DetectorParameters());
  uwar::detect::cvaruco::Detector aruco3(dict, uwar::detect::aruco3_parameters());
  std::vector<std::vector<cv::Point2f>> corners, rejected;
  std::vector<int> ids;
  auto call_opencv = [&](uwar::detect::cvaruco::Detector &opencv) {
    return [&](const cv::Mat &y, uwar::Markers &out) {
      opencv.detect(y, corners, ids, rejected);
      out.clear();
      for (size_t i = 0; i < ids.size(); ++i) {
        uwar::Marker m;
        m.id = ids[i];
        for (int k = 0; k < 4; ++k) m.corners[k] = corners[i][k];
        out.push_back(m);
      }
    };
  };
  std::vector<Result> results;
  for (const auto &[video, truth] : inputs) {
    Clip clip;
    if (!load_clip(video, truth, max_frames, clip)) return 1;
    // Touch every frame once before timing: the first pass over freshly decoded memory was
    // measured 3-4x slower (the first clip's first detector), whatever the detector.
    double touch = 0;
    for (const Frame &f : clip.frames) touch += cv::sum(f.y)[0];
    if (touch < 0) return 1;
    fprintf(stderr, "bench: %s: %zu frames %dx%d\n", clip.name.c_str(), clip.frames.size(),
            GST_VIDEO_INFO_WIDTH(&clip.info), GST_VIDEO_INFO_HEIGHT(&clip.info));
    // Every contestant once per round, rounds repeated: slow drifts of the machine (other
    // load, clock speed) spread over all of them instead of favouring whoever ran first.
    uwar::detect::AprilTagParams ap1, ap2;
    ap1.quad_decimate = 1;
    ap2.quad_decimate = 2;
    uwar::detect::AprilTagDetector at1(uwar::detect::AprilTagFamily::from_aruco(*dict, kFamily), ap1);
    uwar::detect::AprilTagDetector at2(uwar::detect::AprilTagFamily::from_aruco(*dict, kFamily), ap2);
    uwar::detect::UwArucoDetector uw(dict, uwar::detect::UwArucoParams{});
    // uwaruco's fast setting (docs/uwaruco.md): contours searched at a third of 1080p, the
    // shrink ARUco3 uses there, instead of half.
    uwar::detect::UwArucoParams fast;
    fast.max_search_side = 640;
    uwar::detect::UwArucoDetector uw_fast(dict, fast);
    std::vector<std::function<Result()>> contestants = {
        [&] { return run_direct(clip, "cv::aruco::detectMarkers (classic)", call_opencv(classic), 1); },
        [&] { return run_element(clip, "arucodetect", 1); },
        [&] { return run_direct(clip, "cv::aruco::detectMarkers (ARUco3)", call_opencv(aruco3), 1); },
        [&] { return run_element(clip, "aruco3detect", 1); },
        [&] { return run_direct(clip, "uwar::UwArucoDetector (lib)", [&](const cv::Mat &y, uwar::Markers &o) { uw.detect(y, o); }, 1); },
        [&] { return run_element(clip, "uwaruco", 1); },
        [&] { return run_direct(clip, "uwar::UwArucoDetector (lib) max_search_side 640", [&](const cv::Mat &y, uwar::Markers &o) { uw_fast.detect(y, o); }, 1); },
        [&] { return run_element(clip, "uwaruco max-search-side=640", 1); },
        [&] { return run_direct(clip, "libapriltag 6x6_50 quad_decimate 1", [&](const cv::Mat &y, uwar::Markers &o) { at1.detect(y, o); }, 1); },
        [&] { return run_element(clip, "apriltagdetect quad-decimate=1", 1); },
        [&] { return run_direct(clip, "libapriltag 6x6_50 quad_decimate 2", [&](const cv::Mat &y, uwar::Markers &o) { at2.detect(y, o); }, 1); },
        [&] { return run_element(clip, "apriltagdetect quad-decimate=2", 1); },
    };
    const size_t first = results.size();
    for (int round = 0; round < repeats; ++round)
      for (size_t c = 0; c < contestants.size(); ++c) {
        Result r = contestants[c]();
        if (round == 0) results.push_back(r);
        else results[first + c].ms.push_back(r.ms.empty() ? 0 : r.ms[0]);
      }
    for (Frame &f : clip.frames) {
      gst_buffer_unmap(f.buffer, &f.map);
      gst_buffer_unref(f.buffer);
    }
  }
  printf("| clip | detector | kind | ms/frame (median) | min–max | markers | recall | precision |\n");
  printf("|---|---|---|---|---|---|---|---|\n");
  for (const auto &r : results) {
    auto [lo, hi] = std::minmax_element(r.ms.begin(), r.ms.end());
    printf("| %s | %s | %s | %.2f | %.2f–%.2f | %zu | %.3f | %.3f |\n", r.clip.c_str(), r.name.c_str(),
           r.kind.c_str(), median(r.ms), r.ms.empty() ? 0 : *lo, r.ms.empty() ? 0 : *hi, r.score.found,
           r.score.recall(), r.score.precision());
  }
  // Element against the library it wraps: the median over rounds of the per-round ratio
  // (the pairs ran back to back in each round).
  printf("\n| clip | element | library | element / library (median of rounds) | min–max |\n|---|---|---|---|---|\n");
  for (size_t i = 0; i + 1 < results.size(); ++i) {
    const Result &lib = results[i], &el = results[i + 1];
    if (lib.kind != "library" || el.kind != "element" || lib.clip != el.clip) continue;
    std::vector<double> ratio;
    for (size_t k = 0; k < std::min(lib.ms.size(), el.ms.size()); ++k)
      if (lib.ms[k] > 0) ratio.push_back(el.ms[k] / lib.ms[k]);
    if (ratio.empty()) continue;
    auto [lo, hi] = std::minmax_element(ratio.begin(), ratio.end());
    printf("| %s | %s | %s | %.3f | %.3f–%.3f |\n", el.clip.c_str(), el.name.c_str(), lib.name.c_str(),
           median(ratio), *lo, *hi);
  }
  if (!json_path.empty()) {
    // Written whole through uwar/io/files.hpp: atomically, a symlink's target, a device through;
    // a full disk is an error (exit 1), never a truncated file.
    std::string j = "[\n";
    char buf[512];
    for (size_t i = 0; i < results.size(); ++i) {
      const auto &r = results[i];
      snprintf(buf, sizeof buf, "  {\"clip\": \"%s\", \"detector\": \"%s\", \"kind\": \"%s\", \"ms_median\": %.4f, \"ms\": [",
               r.clip.c_str(), r.name.c_str(), r.kind.c_str(), median(r.ms));
      j += buf;
      for (size_t k = 0; k < r.ms.size(); ++k) {
        snprintf(buf, sizeof buf, "%s%.4f", k ? ", " : "", r.ms[k]);
        j += buf;
      }
      snprintf(buf, sizeof buf, "], \"markers\": %zu, \"tp\": %zu, \"fp\": %zu, \"misses\": %zu, \"recall\": %.4f, \"precision\": %.4f}%s\n",
               r.score.found, r.score.tp, r.score.fp, r.score.misses, r.score.recall(), r.score.precision(),
               i + 1 < results.size() ? "," : "");
      j += buf;
    }
    j += "]\n";
    try {
      uwar::io::write_file_replacing(json_path, "bench JSON", j);
    } catch (const std::exception &e) {
      fprintf(stderr, "bench: %s\n", e.what());
      return 1;
    }
  }
  return 0;
}
