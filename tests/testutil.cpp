#include "testutil.h"

#include <cstdlib>
#include <sys/stat.h>

#include <gst/app/gstappsink.h>
#include <gst/app/gstappsrc.h>
#include <gst/video/video.h>
#include <opencv2/imgcodecs.hpp>

#include "uwar/uwarmeta.h"

namespace uwtest {

std::string data_dir() {
  const char *env = std::getenv("UWAR_DATA");
  std::string d = env ? env : std::string(UWAR_SOURCE_DIR) + "/../shared/data";
  struct stat st;
  if (stat((d + "/README.md").c_str(), &st) != 0) return "";
  return d;
}

std::string data_path(const std::string &relative) { return data_dir() + "/" + relative; }

cv::Mat load_bgr(const std::string &relative) {
  cv::Mat m = cv::imread(data_path(relative), cv::IMREAD_COLOR);
  EXPECT_FALSE(m.empty()) << "cannot read " << data_path(relative);
  return m;
}

RunResult::RunResult(RunResult &&o) noexcept
    : buffers(std::move(o.buffers)), messages(std::move(o.messages)), error(std::move(o.error)),
      warnings(std::move(o.warnings)) {
  o.buffers.clear();
  o.messages.clear();
}

RunResult::~RunResult() {
  for (GstBuffer *b : buffers) gst_buffer_unref(b);
  for (GstStructure *s : messages) gst_structure_free(s);
}

static GstFlowReturn on_sample(GstAppSink *sink, gpointer data) {
  auto *res = static_cast<RunResult *>(data);
  GstSample *sample = gst_app_sink_pull_sample(sink);
  if (!sample) return GST_FLOW_ERROR;
  res->buffers.push_back(gst_buffer_ref(gst_sample_get_buffer(sample)));
  gst_sample_unref(sample);
  return GST_FLOW_OK;
}

RunResult run_launch(const std::string &description, const std::vector<cv::Mat> &frames,
                     const std::string &appsrc_caps) {
  RunResult res;
  GError *err = nullptr;
  GstElement *pipeline = gst_parse_launch(description.c_str(), &err);
  if (!pipeline || err) {
    res.error = err ? err->message : "parse failed";
    if (err) g_error_free(err);
    if (pipeline) gst_object_unref(pipeline);
    return res;
  }
  GstElement *sink = gst_bin_get_by_name(GST_BIN(pipeline), "sink");
  if (sink) {
    GstAppSinkCallbacks cb = {};
    cb.new_sample = on_sample;
    gst_app_sink_set_callbacks(GST_APP_SINK(sink), &cb, &res, nullptr);
    g_object_set(sink, "sync", FALSE, NULL);
  }
  GstElement *src = gst_bin_get_by_name(GST_BIN(pipeline), "src");
  if (src) {
    g_object_set(src, "format", GST_FORMAT_TIME, "block", TRUE, NULL);
    if (!appsrc_caps.empty()) {
      GstCaps *caps = gst_caps_from_string(appsrc_caps.c_str());
      g_object_set(src, "caps", caps, NULL);
      gst_caps_unref(caps);
    }
  }
  GstBus *bus = gst_element_get_bus(pipeline);
  const bool started = gst_element_set_state(pipeline, GST_STATE_PLAYING) != GST_STATE_CHANGE_FAILURE;
  if (src && started) {
    for (size_t i = 0; i < frames.size(); ++i) {
      const cv::Mat &f = frames[i];
      // Single-plane raw video has rows padded to 4 bytes, as GstVideoInfo expects.
      const size_t row = f.cols * f.elemSize(), stride = GST_ROUND_UP_4(row);
      GstBuffer *buf = gst_buffer_new_allocate(nullptr, stride * f.rows, nullptr);
      GstMapInfo map;
      gst_buffer_map(buf, &map, GST_MAP_WRITE);
      memset(map.data, 0, map.size);
      for (int y = 0; y < f.rows; ++y) memcpy(map.data + y * stride, f.ptr(y), row);
      gst_buffer_unmap(buf, &map);
      GST_BUFFER_PTS(buf) = i * GST_SECOND / 30;
      GST_BUFFER_DURATION(buf) = GST_SECOND / 30;
      if (gst_app_src_push_buffer(GST_APP_SRC(src), buf) != GST_FLOW_OK) break;
    }
    gst_app_src_end_of_stream(GST_APP_SRC(src));
  }
  for (bool done = false; !done;) {
    // A pipeline that failed to start has its error on the bus already.
    GstMessage *msg = gst_bus_timed_pop(bus, (started ? 60 : 1) * GST_SECOND);
    if (!msg) {
      if (res.error.empty()) res.error = started ? "timeout" : "state change to PLAYING failed";
      break;
    }
    switch (GST_MESSAGE_TYPE(msg)) {
      case GST_MESSAGE_EOS: done = true; break;
      case GST_MESSAGE_ERROR: {
        GError *e = nullptr;
        gchar *dbg = nullptr;
        gst_message_parse_error(msg, &e, &dbg);
        if (res.error.empty()) res.error = std::string(e->message) + " | " + (dbg ? dbg : "");
        g_error_free(e);
        g_free(dbg);
        done = true;
        break;
      }
      case GST_MESSAGE_WARNING: {
        GError *e = nullptr;
        gst_message_parse_warning(msg, &e, nullptr);
        res.warnings.push_back(e->message);
        g_error_free(e);
        break;
      }
      case GST_MESSAGE_ELEMENT:
        if (gst_message_get_structure(msg))
          res.messages.push_back(gst_structure_copy(gst_message_get_structure(msg)));
        break;
      default: break;
    }
    gst_message_unref(msg);
  }
  gst_element_set_state(pipeline, GST_STATE_NULL);
  gst_object_unref(bus);
  if (src) gst_object_unref(src);
  if (sink) gst_object_unref(sink);
  gst_object_unref(pipeline);
  return res;
}

RunResult run_on_image(const cv::Mat &bgr, const std::string &format, const std::string &middle,
                       int repeat) {
  std::vector<cv::Mat> frames(repeat, bgr);
  const std::string desc = "appsrc name=src ! videoconvert ! video/x-raw,format=" + format + " ! " +
                           (middle.empty() ? "" : middle + " ! ") + "appsink name=sink";
  const std::string caps = "video/x-raw,format=BGR,width=" + std::to_string(bgr.cols) +
                           ",height=" + std::to_string(bgr.rows) + ",framerate=30/1";
  return run_launch(desc, frames, caps);
}

std::vector<Found> markers_of(GstBuffer *buffer, const char *detector) {
  std::vector<Found> out;
  UwMarkerMeta *meta = uw_buffer_get_marker_meta(buffer, detector);
  if (!meta) return out;
  for (guint i = 0; i < uw_marker_meta_n_markers(meta); ++i) {
    const UwMarker *m = uw_marker_meta_get_marker(meta, i);
    Found f;
    f.id = m->id;
    f.family = uw_marker_family(m);
    for (int k = 0; k < 8; ++k) f.corners[k] = m->corners[k];
    out.push_back(f);
  }
  return out;
}

}  // namespace uwtest
