// ./uwar bench alloc: heap allocations per frame of every detector and enhancer element
// once running, counted on the element's streaming thread between its sink and src pad
// probes (the element's whole chain: base class, map, algorithm, metas, message).
//
// The counting is a malloc interposer in this executable: malloc, calloc, realloc,
// posix_memalign, aligned_alloc and memalign forward to glibc's __libc_* functions and
// count calls made on a thread whose counting flag is on. operator new goes through
// malloc in libstdc++; GLib's g_malloc and g_slice (2.74) do too. Frames are uwscenesrc's
// env4 render at 1920x1080 in I420, made before the clock starts; the first
// `warm` frames (scratch sizing, first-frame state) are not counted.
//
// usage: bench_alloc [frames] [element...]
#include <malloc.h>

#include <cerrno>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <set>
#include <string>
#include <vector>

#include <gst/app/gstappsrc.h>
#include <gst/gst.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "uwar/scene/scene.hpp"

extern "C" {
void *__libc_malloc(size_t);
void *__libc_calloc(size_t, size_t);
void *__libc_realloc(void *, size_t);
void *__libc_memalign(size_t, size_t);
void __libc_free(void *);
}

namespace {
thread_local bool t_counting = false;
thread_local size_t t_calls = 0, t_bytes = 0;
inline void note(size_t n) {
  if (t_counting) {
    ++t_calls;
    t_bytes += n;
  }
}
}  // namespace

extern "C" {
void *malloc(size_t n) {
  note(n);
  return __libc_malloc(n);
}
void *calloc(size_t a, size_t b) {
  note(a * b);
  return __libc_calloc(a, b);
}
void *realloc(void *p, size_t n) {
  note(n);
  return __libc_realloc(p, n);
}
void *memalign(size_t align, size_t n) {
  note(n);
  return __libc_memalign(align, n);
}
void *aligned_alloc(size_t align, size_t n) {
  note(n);
  return __libc_memalign(align, n);
}
int posix_memalign(void **out, size_t align, size_t n) {
  note(n);
  void *p = __libc_memalign(align, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void free(void *p) { __libc_free(p); }
}

namespace {

struct Counts {
  std::vector<size_t> calls, bytes;
};

GstPadProbeReturn on_enter(GstPad *, GstPadProbeInfo *, gpointer) {
  t_calls = t_bytes = 0;
  t_counting = true;
  return GST_PAD_PROBE_OK;
}

GstPadProbeReturn on_leave(GstPad *, GstPadProbeInfo *, gpointer data) {
  t_counting = false;
  auto *c = static_cast<Counts *>(data);
  c->calls.push_back(t_calls);
  c->bytes.push_back(t_bytes);
  return GST_PAD_PROBE_OK;
}

size_t median(std::vector<size_t> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Runs `element` over the frames; returns the counts of the frames after `warm`.
bool run(const std::string &element, const std::string &format, const std::vector<cv::Mat> &frames, int w, int h,
         int warm, Counts &out) {
  const std::string desc = "appsrc name=src format=time max-bytes=0 caps=video/x-raw,format=" + format + ",width=" +
                           std::to_string(w) + ",height=" + std::to_string(h) + ",framerate=30/1 ! " + element +
                           " name=e qos=false ! fakesink sync=false";
  GError *err = nullptr;
  GstElement *p = gst_parse_launch(desc.c_str(), &err);
  if (!p || err) {
    std::fprintf(stderr, "bench_alloc: %s: %s\n", element.c_str(), err ? err->message : "?");
    if (err) g_error_free(err);
    if (p) gst_object_unref(p);
    return false;
  }
  Counts c;
  GstElement *e = gst_bin_get_by_name(GST_BIN(p), "e");
  GstPad *in = gst_element_get_static_pad(e, "sink"), *o = gst_element_get_static_pad(e, "src");
  gst_pad_add_probe(in, GST_PAD_PROBE_TYPE_BUFFER, on_enter, nullptr, nullptr);
  gst_pad_add_probe(o, GST_PAD_PROBE_TYPE_BUFFER, on_leave, &c, nullptr);
  gst_object_unref(in);
  gst_object_unref(o);
  gst_object_unref(e);
  GstElement *src = gst_bin_get_by_name(GST_BIN(p), "src");
  for (size_t i = 0; i < frames.size(); ++i) {
    const size_t size = frames[i].total() * frames[i].elemSize();
    GstBuffer *b = gst_buffer_new_allocate(nullptr, size, nullptr);
    gst_buffer_fill(b, 0, frames[i].data, size);
    GST_BUFFER_PTS(b) = i * GST_SECOND / 30;
    GST_BUFFER_DURATION(b) = GST_SECOND / 30;
    gst_app_src_push_buffer(GST_APP_SRC(src), b);
  }
  gst_app_src_end_of_stream(GST_APP_SRC(src));
  gst_object_unref(src);
  gst_element_set_state(p, GST_STATE_PLAYING);
  GstBus *bus = gst_element_get_bus(p);
  GstMessage *msg = gst_bus_timed_pop_filtered(bus, 600 * GST_SECOND,
                                               (GstMessageType) (GST_MESSAGE_EOS | GST_MESSAGE_ERROR));
  bool ok = msg && GST_MESSAGE_TYPE(msg) == GST_MESSAGE_EOS;
  if (!ok) std::fprintf(stderr, "bench_alloc: %s: pipeline error\n", element.c_str());
  if (msg) gst_message_unref(msg);
  gst_object_unref(bus);
  gst_element_set_state(p, GST_STATE_NULL);
  gst_object_unref(p);
  const size_t skip = std::min(c.calls.size(), (size_t) warm);
  out.calls.assign(c.calls.begin() + skip, c.calls.end());
  out.bytes.assign(c.bytes.begin() + skip, c.bytes.end());
  return ok;
}

}  // namespace

int main(int argc, char **argv) {
  gst_init(&argc, &argv);
  cv::setNumThreads(1);  // OpenCV's pool threads would allocate off the counted thread
  const int n = argc > 1 ? std::max(20, atoi(argv[1])) : 60;
  const int warm = 10;
  std::set<std::string> only(argv + std::min(argc, 2), argv + argc);
  const int W = 1920, H = 1080;
  uwar::scene::SceneParams sp;
  uwar::scene::apply_environment("env4", sp);
  sp.width = W;
  sp.height = H;
  uwar::scene::SceneRenderer renderer(sp);
  std::vector<cv::Mat> frames(n), rgb_frames(n);
  cv::Mat bgr;
  uwar::scene::FrameTruth truth;
  for (int i = 0; i < n; ++i) {
    renderer.render((uint64_t) i * 30, bgr, truth);  // a second apart: the camera moves
    cv::cvtColor(bgr, frames[i], cv::COLOR_BGR2YUV_I420);
    cv::cvtColor(bgr, rgb_frames[i], cv::COLOR_BGR2RGB);  // 5760-byte rows: no padding
  }
  const char *elements[] = {"arucodetect", "aruco3detect", "uwaruco", "apriltagdetect",
                            "uwgaussian sigma=1", "uwmedian", "uwbilateral", "uwhisteq", "uwclahe",
                            "uwdeblur", "uwwb", "uwmbwb", "uwfusion", "uwbcp"};
  // The wrapped libraries' allocations do not depend on the format; uwar's own code differs
  // on packed RGB (luma extraction, and for Y enhancers writing the change back).
  const std::set<std::string> library_wrappers = {"arucodetect", "aruco3detect", "apriltagdetect"};
  std::printf("| element | format | allocations per frame (median) | min–max | bytes per frame (median) |\n");
  std::printf("|---|---|---|---|---|\n");
  int failed = 0;
  for (const char *format : {"I420", "RGB"})
    for (const char *el : elements) {
      const std::string name = std::string(el).substr(0, std::string(el).find(' '));
      if (!only.empty() && !only.count(name)) continue;
      if (std::string(format) == "RGB" && library_wrappers.count(name)) continue;
      Counts c;
      if (!run(el, format, std::string(format) == "RGB" ? rgb_frames : frames, W, H, warm, c)) {
        ++failed;
        continue;
      }
      auto [lo, hi] = std::minmax_element(c.calls.begin(), c.calls.end());
      std::printf("| %s | %s | %zu | %zu–%zu | %zu |\n", el, format, median(c.calls), c.calls.empty() ? 0 : *lo,
                  c.calls.empty() ? 0 : *hi, median(c.bytes));
      std::fflush(stdout);
    }
  return failed ? 1 : 0;
}
