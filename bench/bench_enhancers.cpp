// ms per 1920x1080 frame of each enhancer on one thread: the lib function alone, and the
// element in "appsrc ! element ! fakesink". Usage: bench_enhancers [runs] [element...]
//
// Fair comparison: both sides get the same format (the element's input format, no
// videoconvert in the pipeline), the same bytes at the same (64-byte) alignment, and one
// fresh buffer per run made
// before the clock starts (the appsrc queue is filled before PLAYING; the lib side gets
// as many copies), so cache state matches. The lib side does what the element must do
// for that format (packed RGB through the luma for Y enhancers, the 4:2:0 <-> RGB round
// trip for colour enhancers). Time is per-thread CPU time (CLOCK_THREAD_CPUTIME_ID):
// other processes on a shared machine do not count. For the element it is taken by pad
// probes on its sink and src pads, so it is the element's whole chain (base class, map,
// property snapshot, metas); the element's own UwTimingMeta entry (wall clock, transform
// only) is printed too. Medians over the runs.
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <functional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <gst/app/gstappsrc.h>
#include <gst/gst.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pin_cpu.hpp"
#include "thread_time.hpp"
#include "uwar/enhance/auto.hpp"
#include "uwar/enhance/bcp.hpp"
#include "uwar/enhance/filters.hpp"
#include "uwar/enhance/fusion.hpp"
#include "uwar/enhance/white_balance.hpp"
#include "uwar/imgproc/yuv420.hpp"
#include "uwar/uwarmeta.h"

namespace {

const int W = 1920, H = 1080;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? -1 : v[v.size() / 2];
}

cv::Mat scene_rgb() {
  cv::Mat img(H, W, CV_8UC3);
  cv::RNG rng(1);
  rng.fill(img, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(img, img, cv::Size(), 6);  // structure at several scales, not white noise
  cv::Mat noise(H, W, CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 24);
  img += noise;
  return img;
}

// A frame of `format` as contiguous bytes in GStreamer's layout (1920 is a multiple of
// 8, so no row padding): GRAY8 H x W, RGB/BGR H x 3W, I420 (3H/2) x W.
cv::Mat frame_bytes(const cv::Mat &rgb, const std::string &format) {
  cv::Mat out;
  if (format == "GRAY8") cv::cvtColor(rgb, out, cv::COLOR_RGB2GRAY);
  else if (format == "RGB") out = rgb.clone();
  else if (format == "BGR") cv::cvtColor(rgb, out, cv::COLOR_RGB2BGR);
  else if (format == "I420") cv::cvtColor(rgb, out, cv::COLOR_RGB2YUV_I420);
  return out;
}

uwar::imgproc::Yuv420Views i420_views(cv::Mat &f) {
  uwar::imgproc::Yuv420Views v;
  v.y = cv::Mat(H, W, CV_8UC1, f.data, W);  // not rowRange: see y_lib
  v.u = cv::Mat(H / 2, W / 2, CV_8UC1, f.ptr(H));
  v.v = cv::Mat(H / 2, W / 2, CV_8UC1, f.ptr(H) + (W / 2) * (H / 2));
  return v;
}

// Lib side on `runs` fresh copies of the frame, in place, as the element gets them. On a
// thread of its own, as the element's streaming thread: on the process's main thread the
// functions that allocate big temporaries (CLAHE, WB, deblur, fusion, BCP) were measured
// 20-35 % slower here (likely glibc's main arena giving memory back and faulting it in).
// The frames are GstBuffers allocated and filled as the element's are (64-byte aligned,
// the same allocator), mapped: where memory lands (pages, TLB, cache sets) was measured to
// move the memory-bound enhancers by up to 7 % between cv::Mat clones and GstBuffers.
GstBuffer *frame_buffer(const cv::Mat &frame) {
  const size_t size = frame.total() * frame.elemSize();
  GstAllocationParams params;
  gst_allocation_params_init(&params);
  params.align = 63;
  GstBuffer *buf = gst_buffer_new_allocate(nullptr, size, &params);
  gst_buffer_fill(buf, 0, frame.data, size);
  return buf;
}

double time_lib(const std::function<void(cv::Mat &)> &fn, const cv::Mat &frame, int runs) {
  std::vector<GstBuffer *> buffers(runs + 1);
  std::vector<GstMapInfo> maps(runs + 1);
  std::vector<cv::Mat> frames(runs + 1);
  for (int i = 0; i <= runs; ++i) {
    buffers[i] = frame_buffer(frame);
    gst_buffer_map(buffers[i], &maps[i], GST_MAP_READWRITE);
    frames[i] = cv::Mat(frame.rows, frame.cols, frame.type(), maps[i].data);
  }
  std::vector<double> ms;
  std::thread worker([&] {
    for (int i = 0; i <= runs; ++i) {
      const double t0 = thread_ms();
      fn(frames[i]);
      if (i > 0) ms.push_back(thread_ms() - t0);  // the first allocates the scratch
    }
  });
  worker.join();
  for (int i = 0; i <= runs; ++i) {
    gst_buffer_unmap(buffers[i], &maps[i]);
    gst_buffer_unref(buffers[i]);
  }
  return median(ms);
}

struct ElementTimes {
  double cpu = -1, meta = -1;
};

struct ProbeData {
  double t_in = 0;
  std::vector<double> cpu, meta;
  GQuark name = 0;
};

ElementTimes time_element(const std::string &element, const std::string &format, const cv::Mat &frame, int runs) {
  const std::string desc = "appsrc name=src format=time max-bytes=0 max-buffers=0 caps=video/x-raw,format=" + format +
                           ",width=" + std::to_string(W) + ",height=" + std::to_string(H) +
                           ",framerate=30/1 ! " + element + " name=e ! fakesink sync=false";
  GError *err = nullptr;
  GstElement *pipeline = gst_parse_launch(desc.c_str(), &err);
  if (err) {
    std::fprintf(stderr, "%s: %s\n", element.c_str(), err->message);
    g_error_free(err);
    if (pipeline) gst_object_unref(pipeline);
    return {};
  }
  ProbeData d;
  d.name = g_quark_from_string("e");
  GstElement *e = gst_bin_get_by_name(GST_BIN(pipeline), "e");
  GstPad *sinkpad = gst_element_get_static_pad(e, "sink"), *srcpad = gst_element_get_static_pad(e, "src");
  gst_pad_add_probe(sinkpad, GST_PAD_PROBE_TYPE_BUFFER, [](GstPad *, GstPadProbeInfo *, gpointer p) {
    static_cast<ProbeData *>(p)->t_in = thread_ms();
    return GST_PAD_PROBE_OK;
  }, &d, nullptr);
  gst_pad_add_probe(srcpad, GST_PAD_PROBE_TYPE_BUFFER, [](GstPad *, GstPadProbeInfo *info, gpointer p) {
    ProbeData &d = *static_cast<ProbeData *>(p);
    d.cpu.push_back(thread_ms() - d.t_in);
    UwTimingMeta *t = uw_buffer_get_timing_meta(GST_PAD_PROBE_INFO_BUFFER(info));
    if (t)
      for (guint i = 0; i < t->entries->len; ++i)
        if (g_array_index(t->entries, UwTiming, i).element == d.name)
          d.meta.push_back(g_array_index(t->entries, UwTiming, i).time_us / 1000.0);
    return GST_PAD_PROBE_OK;
  }, &d, nullptr);
  gst_object_unref(sinkpad);
  gst_object_unref(srcpad);
  gst_object_unref(e);
  // Every buffer is made and queued before the pipeline runs.
  GstElement *src = gst_bin_get_by_name(GST_BIN(pipeline), "src");
  for (int i = 0; i <= runs; ++i) {
    GstBuffer *buf = frame_buffer(frame);  // as the lib side's
    GST_BUFFER_PTS(buf) = i * GST_SECOND / 30;
    gst_app_src_push_buffer(GST_APP_SRC(src), buf);
  }
  gst_app_src_end_of_stream(GST_APP_SRC(src));
  gst_element_set_state(pipeline, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(pipeline);
  GstMessage *msg = gst_bus_timed_pop_filtered(bus, 600 * GST_SECOND,
                                               (GstMessageType) (GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  if (!msg || GST_MESSAGE_TYPE(msg) == GST_MESSAGE_ERROR) std::fprintf(stderr, "%s %s: pipeline error\n", element.c_str(), format.c_str());
  if (msg) gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(pipeline, GST_STATE_NULL);
  gst_object_unref(src);
  gst_object_unref(pipeline);
  // The first buffer allocates the element's scratch.
  if (!d.cpu.empty()) d.cpu.erase(d.cpu.begin());
  if (!d.meta.empty()) d.meta.erase(d.meta.begin());
  return {median(d.cpu), median(d.meta)};
}

}  // namespace

int main(int argc, char **argv) {
  // One core for every thread, as bench_detectors: lib and element never differ by core.
  pin_to_one_cpu();
  gst_init(&argc, &argv);
  cv::setNumThreads(1);
  const int runs = argc > 1 ? std::max(3, atoi(argv[1])) : 15;
  // Lib and element alternate over this many rounds (lib first, then element first, ...):
  // a slow phase of the shared VM then hits both; the overhead is the median of the
  // rounds' ratios.
  const int rounds = 3;
  std::set<std::string> only(argv + std::min(argc, 2), argv + argc);
  const cv::Mat rgb = scene_rgb();

  cv::Mat scratch, y_scratch, rgb_scratch, lut, mask, out;
  uwar::imgproc::Clahe clahe;
  uwar::enhance::AutoEnhancer autoenh;
  uwar::imgproc::BilateralFilter bilateral;
  uwar::imgproc::GaussianBlur blur;
  uwar::enhance::RgbHistograms hist;
  uwar::imgproc::Yuv420Rgb yuv;
  uwar::enhance::FusionEnhancer fusion;
  uwar::enhance::BcpEnhancer bcp;
  const uwar::imgproc::PackedLayout rgb_layout{3, 0, 1, 2};

  using YFn = std::function<void(cv::Mat &)>;
  using CFn = std::function<void(cv::Mat &, const uwar::imgproc::PackedLayout &)>;
  // Y enhancers: on the luma plane itself, or packed RGB through its luma (as the element).
  auto y_lib = [&](YFn fn, const std::string &format) -> std::function<void(cv::Mat &)> {
    if (format == "RGB")
      return [&, fn](cv::Mat &f) {
        cv::Mat packed(H, W, CV_8UC3, f.data);
        uwar::enhance::packed_luma(packed, rgb_layout, y_scratch);
        fn(y_scratch);
        uwar::enhance::apply_luma_change(packed, rgb_layout, y_scratch);
      };
    // A plain header on the Y plane, as the element makes: a rowRange() view would be a
    // submatrix, and OpenCV's filters then read the chroma rows below as their border.
    return [fn](cv::Mat &f) {
      cv::Mat y(H, W, CV_8UC1, f.data, W);
      fn(y);
    };
  };
  // Colour enhancers: packed in place, or I420 through the RGB round trip (as the element).
  auto c_lib = [&](CFn fn, const std::string &format) -> std::function<void(cv::Mat &)> {
    if (format == "I420")
      return [&, fn](cv::Mat &f) {
        uwar::imgproc::Yuv420Views v = i420_views(f);
        yuv.to_rgb(v, rgb_scratch);
        fn(rgb_scratch, rgb_layout);
        yuv.from_rgb(rgb_scratch, v);
      };
    const uwar::imgproc::PackedLayout layout = format == "BGR" ? uwar::imgproc::PackedLayout{3, 2, 1, 0} : rgb_layout;
    return [fn, layout](cv::Mat &f) {
      cv::Mat packed(H, W, CV_8UC3, f.data);
      fn(packed, layout);
    };
  };

  struct Row {
    const char *element;
    std::vector<std::string> formats;
    YFn y;
    CFn c;
  };
  const std::vector<std::string> y_formats = {"GRAY8", "I420", "RGB"}, c_formats = {"RGB", "I420"};
  const std::vector<Row> rows = {
      {"uwgaussian", y_formats, [&](cv::Mat &y) { uwar::enhance::gaussian(y, 0.4, blur); }, nullptr},
      {"uwmedian", y_formats, [&](cv::Mat &y) { uwar::enhance::median(y, 3, scratch); }, nullptr},
      {"uwbilateral", {"GRAY8"}, [&](cv::Mat &y) { uwar::enhance::bilateral(y, 2.0, 4.0, bilateral); }, nullptr},
      {"uwhisteq", y_formats, [](cv::Mat &y) { uwar::enhance::equalize(y); }, nullptr},
      {"uwclahe", y_formats, [&](cv::Mat &y) { clahe.apply(y, 2.0, 8, 8); }, nullptr},
      {"uwdeblur", y_formats, [&](cv::Mat &y) { uwar::enhance::unsharp(y, 2.8, 1.9, blur, scratch); }, nullptr},
      {"uwwb", c_formats, nullptr, [&](cv::Mat &img, const uwar::imgproc::PackedLayout &l) {
         uwar::enhance::white_balance(img, l, 2, 98, hist, lut);
       }},
      // With no detector downstream the element has no marker: its whole-frame fallback.
      {"uwmbwb", c_formats, nullptr, [&](cv::Mat &img, const uwar::imgproc::PackedLayout &l) {
         uwar::enhance::rgb_histograms(img, l, hist);
         uwar::enhance::stretch_lut(uwar::enhance::percentile_stretch(hist, 3, 97), l, lut);
         uwar::enhance::apply_lut(img, lut);
       }},
      {"uwfusion", {"BGR"}, nullptr, [&](cv::Mat &img, const uwar::imgproc::PackedLayout &) {
         fusion.apply(img, out);
         out.copyTo(img);
       }},
      {"uwbcp", {"BGR"}, nullptr, [&](cv::Mat &img, const uwar::imgproc::PackedLayout &) {
         bcp.apply(img, out);
         out.copyTo(img);
       }},
      // uwauto held on each of its costliest arms (no detector downstream: no probe is ever
      // scored, so a free choice would mostly pass through; these are its per-frame worst cases).
      {"uwauto arms=clahe4 initial=clahe4", y_formats, [&](cv::Mat &y) { autoenh.apply(y, uwar::enhance::kAutoClahe4, {}, 0, 0); }, nullptr},
      {"uwauto arms=deblur4 initial=deblur4", y_formats, [&](cv::Mat &y) { autoenh.apply(y, uwar::enhance::kAutoDeblur4, {}, 0, 0); }, nullptr},
      {"uwauto arms=mbstretch initial=mbstretch", y_formats, [&](cv::Mat &y) { autoenh.apply(y, uwar::enhance::kAutoMarkerStretch, {}, 0, 0); }, nullptr},
      // The colour arms: the colour elements' code through the same RGB round trip.
      {"uwauto arms=wb initial=wb", c_formats, nullptr, [&](cv::Mat &img, const uwar::imgproc::PackedLayout &l) {
         autoenh.apply_color(img, l, uwar::enhance::kAutoWb, {}, 0, 0);
       }},
      {"uwauto arms=mbwb initial=mbwb", c_formats, nullptr, [&](cv::Mat &img, const uwar::imgproc::PackedLayout &l) {
         autoenh.apply_color(img, l, uwar::enhance::kAutoMbwb, {}, 0, 0);
       }},
  };

  std::printf("1920x1080, one thread (cv::setNumThreads(1)), thread CPU time, median of %d runs per round, "
              "%d rounds, ms per frame\n\n", runs, rounds);
  std::printf("| element | format | lib | element (chain) | overhead (median of rounds) | min–max | "
              "element (UwTimingMeta, wall) |\n|---|---|---|---|---|---|---|\n");
  for (const Row &r : rows) {
    if (!only.empty() && !only.count(r.element) &&
        !only.count(std::string(r.element).substr(0, std::string(r.element).find(' '))))
      continue;
    for (const std::string &format : r.formats) {
      const cv::Mat frame = frame_bytes(rgb, format);
      const int n = std::string(r.element) == "uwfusion" || std::string(r.element) == "uwbilateral"
                        ? std::min(runs, 7) : runs;  // slow ones: fewer runs
      const auto lib_fn = r.y ? y_lib(r.y, format) : c_lib(r.c, format);
      std::vector<double> libs, cpus, metas, ratios;
      for (int round = 0; round < rounds; ++round) {
        double lib;
        ElementTimes el;
        if (round % 2 == 0) {
          lib = time_lib(lib_fn, frame, n);
          el = time_element(r.element, format, frame, n);
        } else {
          el = time_element(r.element, format, frame, n);
          lib = time_lib(lib_fn, frame, n);
        }
        libs.push_back(lib);
        cpus.push_back(el.cpu);
        metas.push_back(el.meta);
        ratios.push_back(el.cpu / lib);
      }
      const auto [lo, hi] = std::minmax_element(ratios.begin(), ratios.end());
      std::printf("| %s | %s | %.2f | %.2f | %+.1f %% | %+.1f – %+.1f %% | %.2f |\n", r.element, format.c_str(),
                  median(libs), median(cpus), 100.0 * (median(ratios) - 1.0), 100.0 * (*lo - 1.0),
                  100.0 * (*hi - 1.0), median(metas));
      std::fflush(stdout);
    }
  }
  std::printf("\nlib: the lib function on a fresh copy of the frame in that format (for RGB input to a Y\n"
              "enhancer: luma out and back; for I420 input to a colour enhancer: the RGB round trip).\n"
              "element (chain): from the element's sink pad to its src pad, thread CPU time.\n");
  return 0;
}
