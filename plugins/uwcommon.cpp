#include "uwcommon.h"

#include <cerrno>
#include <cmath>
#include <map>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <string>

#include "uwar/uwarmeta.h"

gboolean uw_format_has_luma_plane(GstVideoFormat format) {
  switch (format) {
    case GST_VIDEO_FORMAT_GRAY8: case GST_VIDEO_FORMAT_I420: case GST_VIDEO_FORMAT_YV12:
    case GST_VIDEO_FORMAT_NV12: case GST_VIDEO_FORMAT_NV21: case GST_VIDEO_FORMAT_Y42B:
    case GST_VIDEO_FORMAT_Y444:
      return TRUE;
    default:
      return FALSE;
  }
}

gboolean uw_packed_layout(const GstVideoInfo *info, uwar::imgproc::PackedLayout *layout) {
  const GstVideoFormatInfo *f = info->finfo;
  if (!GST_VIDEO_FORMAT_INFO_IS_RGB(f) || GST_VIDEO_FORMAT_INFO_N_PLANES(f) != 1 ||
      GST_VIDEO_FORMAT_INFO_BITS(f) != 8)
    return FALSE;
  const int ps = GST_VIDEO_FORMAT_INFO_PSTRIDE(f, 0);
  if (ps != 3 && ps != 4) return FALSE;
  layout->pixel_stride = ps;
  layout->r = GST_VIDEO_FORMAT_INFO_POFFSET(f, GST_VIDEO_COMP_R);
  layout->g = GST_VIDEO_FORMAT_INFO_POFFSET(f, GST_VIDEO_COMP_G);
  layout->b = GST_VIDEO_FORMAT_INFO_POFFSET(f, GST_VIDEO_COMP_B);
  return TRUE;
}

cv::Mat uw_plane_view(GstVideoFrame *frame, guint plane) {
  const GstVideoFormatInfo *f = frame->info.finfo;
  const int comp = plane;  /* plane i holds component i for every format we take */
  int w = GST_VIDEO_FRAME_COMP_WIDTH(frame, comp);
  int h = GST_VIDEO_FRAME_COMP_HEIGHT(frame, comp);
  int channels = GST_VIDEO_FORMAT_INFO_PSTRIDE(f, comp);
  if (GST_VIDEO_FORMAT_INFO_N_PLANES(f) == 1) {  /* packed: the whole pixel */
    w = GST_VIDEO_FRAME_WIDTH(frame);
    h = GST_VIDEO_FRAME_HEIGHT(frame);
  }
  return uwar::imgproc::plane_view(static_cast<uint8_t *>(GST_VIDEO_FRAME_PLANE_DATA(frame, plane)), w, h,
                          GST_VIDEO_FRAME_PLANE_STRIDE(frame, plane), channels);
}

cv::Mat uw_gray_of(GstVideoFrame *frame, cv::Mat &scratch) {
  if (uw_format_has_luma_plane(GST_VIDEO_FRAME_FORMAT(frame)))
    return uwar::imgproc::plane_view(static_cast<uint8_t *>(GST_VIDEO_FRAME_PLANE_DATA(frame, 0)),
                            GST_VIDEO_FRAME_WIDTH(frame), GST_VIDEO_FRAME_HEIGHT(frame),
                            GST_VIDEO_FRAME_PLANE_STRIDE(frame, 0));
  uwar::imgproc::PackedLayout layout;
  if (!uw_packed_layout(&frame->info, &layout)) return cv::Mat();
  uwar::imgproc::packed_to_gray(uw_plane_view(frame, 0), layout, scratch);
  return scratch;
}

void uw_add_video_pad_templates(GstElementClass *klass, const char *formats) {
  gchar *desc = g_strdup_printf("video/x-raw, format = (string) { %s }, width = (int) [ 1, max ], "
                                "height = (int) [ 1, max ], framerate = (fraction) [ 0, max ]", formats);
  GstCaps *caps = gst_caps_from_string(desc);
  g_free(desc);
  gst_element_class_add_pad_template(klass, gst_pad_template_new("sink", GST_PAD_SINK, GST_PAD_ALWAYS, caps));
  gst_element_class_add_pad_template(klass, gst_pad_template_new("src", GST_PAD_SRC, GST_PAD_ALWAYS, caps));
  gst_caps_unref(caps);
}

gboolean uw_is_uwar_meta(const GstMeta *meta) {
  const GType api = meta->info->api;
  return api == UW_MARKER_META_API_TYPE || api == UW_TIMING_META_API_TYPE;
}

namespace {

GObject *uw_factory_named_constructor(GType type, guint n, GObjectConstructParam *params);

/* The constructor our class chain had before uw_element_class_name_by_factory. */
GObjectClass *class_before_ours(GType type) {
  GObjectClass *k = G_OBJECT_CLASS(g_type_class_peek(type));
  while (k && k->constructor == uw_factory_named_constructor)
    k = G_OBJECT_CLASS(g_type_class_peek_parent(k));
  return k;
}

GObject *uw_factory_named_constructor(GType type, guint n, GObjectConstructParam *params) {
  bool named = false;
  for (guint i = 0; i < n; i++)
    if (g_strcmp0(params[i].pspec->name, "name") == 0 && g_value_get_string(params[i].value)) named = true;
  GObject *object = class_before_ours(type)->constructor(type, n, params);
  GstElementFactory *factory = gst_element_get_factory(GST_ELEMENT(object));
  if (!named && factory) {
    /* Numbered per factory, never reused, like gst_object_set_name_default. */
    static GMutex lock;
    static auto &counts = *new std::map<std::string, guint>();
    const std::string base = GST_OBJECT_NAME(factory);
    g_mutex_lock(&lock);
    const guint count = counts[base]++;
    g_mutex_unlock(&lock);
    gchar *name = g_strdup_printf("%s%u", base.c_str(), count);
    gst_object_set_name(GST_OBJECT(object), name);
    g_free(name);
  }
  return object;
}

}  // namespace

void uw_element_class_name_by_factory(GObjectClass *klass) {
  klass->constructor = uw_factory_named_constructor;
}

/* The problem last posted for caps (a g_strdup'd string on the element), so that the same
 * caps offered again by upstream's retries (videotestsrc tries 7 times) post it once. */
static GQuark caps_refusal_quark() {
  static const GQuark q = g_quark_from_static_string("uw-caps-refusal");
  return q;
}

void uw_settings_refusal_forget(GstElement *element) {
  g_object_set_qdata_full(G_OBJECT(element), caps_refusal_quark(), NULL, NULL);
}

gboolean uw_settings_checked(GstElement *element, gboolean ok, const std::string &problem, int width) {
  if (ok || !width) uw_settings_refusal_forget(element);  /* at start, or caps that work */
  if (ok) return ok;
  if (width) {
    const char *last = (const char *) g_object_get_qdata(G_OBJECT(element), caps_refusal_quark());
    if (last && problem == last) {
      GST_DEBUG_OBJECT(element, "caps refused again: %s (posted once)", problem.c_str());
      return ok;
    }
    g_object_set_qdata_full(G_OBJECT(element), caps_refusal_quark(), g_strdup(problem.c_str()), g_free);
  }
  GST_ELEMENT_ERROR(element, RESOURCE, SETTINGS, ("%s", problem.c_str()),
                    ("%s: impossible settings%s", GST_OBJECT_NAME(element), width ? " for these caps" : ""));
  return ok;
}

gboolean uw_check_input_file(GstElement *element, const char *property, const std::string &path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) {
    const int err = errno;
    if (err == ENOENT || err == ENOTDIR) {
      GST_ELEMENT_ERROR(element, RESOURCE, NOT_FOUND, ("%s '%s': no such file", property, path.c_str()),
                        ("%s", g_strerror(err)));
    } else {
      GST_ELEMENT_ERROR(element, RESOURCE, OPEN_READ, ("%s '%s': cannot be read", property, path.c_str()),
                        ("%s", g_strerror(err)));
    }
    return FALSE;
  }
  if (S_ISDIR(st.st_mode)) {
    GST_ELEMENT_ERROR(element, RESOURCE, OPEN_READ, ("%s '%s': is a directory", property, path.c_str()), (NULL));
    return FALSE;
  }
  /* A FIFO, a device or a socket is no settings file: a loader would block on it or read without end. */
  if (!S_ISREG(st.st_mode)) {
    GST_ELEMENT_ERROR(element, RESOURCE, OPEN_READ,
                      ("%s '%s': is not a regular file (a FIFO, a device, ...)", property, path.c_str()), (NULL));
    return FALSE;
  }
  /* Non-blocking: a FIFO without a writer must not hang the state change. */
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    GST_ELEMENT_ERROR(element, RESOURCE, OPEN_READ, ("%s '%s': cannot be opened", property, path.c_str()),
                      ("%s", g_strerror(err)));
    return FALSE;
  }
  ::close(fd);
  return TRUE;
}

const char *uw_enum_nick(GType type, int value) {
  GEnumClass *klass = G_ENUM_CLASS(g_type_class_ref(type));
  const GEnumValue *v = g_enum_get_value(klass, value);
  const char *nick = v ? v->value_nick : "";  /* static strings of a static enum */
  g_type_class_unref(klass);
  return nick;
}

int uw_enum_value(GType type, const std::string &nick, int fallback) {
  GEnumClass *klass = G_ENUM_CLASS(g_type_class_ref(type));
  const GEnumValue *v = g_enum_get_value_by_nick(klass, nick.c_str());
  const int r = v ? v->value : fallback;
  g_type_class_unref(klass);
  return r;
}

std::vector<double> uw_value_array_doubles(const GValue *value) {
  std::vector<double> out;
  const guint n = gst_value_array_get_size(value);
  for (guint i = 0; i < n; i++) {
    const GValue *v = gst_value_array_get_value(value, i);
    if (G_VALUE_HOLDS_DOUBLE(v)) out.push_back(g_value_get_double(v));
    else if (G_VALUE_HOLDS_FLOAT(v)) out.push_back(g_value_get_float(v));
    else if (G_VALUE_HOLDS_INT(v)) out.push_back(g_value_get_int(v));
    else out.push_back(NAN);  /* refused by the element's check at start */
  }
  return out;
}

void uw_value_array_set_doubles(GValue *value, const std::vector<double> &v) {
  for (double x : v) {
    GValue item = G_VALUE_INIT;
    g_value_init(&item, G_TYPE_DOUBLE);
    g_value_set_double(&item, x);
    gst_value_array_append_and_take_value(value, &item);
  }
}
