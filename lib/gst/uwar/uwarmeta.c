/* uwar marker and timing metadata. See uwarmeta.h and docs/metadata.md. */
#include "uwarmeta.h"

#include <math.h>
#include <string.h>
#include <gst/video/video.h>

/* ---------------------------------------------------------------- markers */

GType
uw_marker_meta_api_get_type (void)
{
  static GType type = 0;
  /* video/size/orientation: videoconvert and videoscale keep it (scaling the corners). */
  static const gchar *tags[] = { GST_META_TAG_VIDEO_STR, GST_META_TAG_VIDEO_SIZE_STR,
    GST_META_TAG_VIDEO_ORIENTATION_STR, NULL };
  if (g_once_init_enter (&type)) {
    GType t = gst_meta_api_type_register ("UwMarkerMetaAPI", tags);
    g_once_init_leave (&type, t);
  }
  return type;
}

static gboolean
uw_marker_meta_init (GstMeta *meta, gpointer params, GstBuffer *buffer)
{
  UwMarkerMeta *m = (UwMarkerMeta *) meta;
  m->flags = UW_MARKER_META_FLAG_NONE;
  m->detector = 0;
  m->width = m->height = 0;
  m->frame = 0;
  m->detect_time_us = 0;
  m->markers = g_array_sized_new (FALSE, TRUE, sizeof (UwMarker), 16);
  m->boards = g_array_new (FALSE, TRUE, sizeof (UwBoardPose));
  m->has_camera = FALSE;
  memset (m->camera_matrix, 0, sizeof (m->camera_matrix));
  memset (m->distortion, 0, sizeof (m->distortion));
  memset (m->camera_rvec, 0, sizeof (m->camera_rvec));
  memset (m->camera_tvec, 0, sizeof (m->camera_tvec));
  return TRUE;
}

static void
uw_marker_meta_free (GstMeta *meta, GstBuffer *buffer)
{
  UwMarkerMeta *m = (UwMarkerMeta *) meta;
  g_array_unref (m->markers);
  g_array_unref (m->boards);
}

static void
copy_fields (UwMarkerMeta *dst, const UwMarkerMeta *src)
{
  dst->flags = src->flags;
  dst->detector = src->detector;
  dst->width = src->width;
  dst->height = src->height;
  dst->frame = src->frame;
  dst->detect_time_us = src->detect_time_us;
  g_array_set_size (dst->markers, 0);
  g_array_append_vals (dst->markers, src->markers->data, src->markers->len);
  g_array_set_size (dst->boards, 0);
  g_array_append_vals (dst->boards, src->boards->data, src->boards->len);
  dst->has_camera = src->has_camera;
  memcpy (dst->camera_matrix, src->camera_matrix, sizeof (dst->camera_matrix));
  memcpy (dst->distortion, src->distortion, sizeof (dst->distortion));
  memcpy (dst->camera_rvec, src->camera_rvec, sizeof (dst->camera_rvec));
  memcpy (dst->camera_tvec, src->camera_tvec, sizeof (dst->camera_tvec));
}

static gboolean
uw_marker_meta_transform (GstBuffer *dest, GstMeta *meta, GstBuffer *buffer,
    GQuark type, gpointer data)
{
  const UwMarkerMeta *src = (const UwMarkerMeta *) meta;
  UwMarkerMeta *dst;

  if (GST_META_TRANSFORM_IS_COPY (type)) {
    dst = (UwMarkerMeta *) gst_buffer_add_meta (dest, UW_MARKER_META_INFO, NULL);
    if (!dst)
      return FALSE;
    copy_fields (dst, src);
    return TRUE;
  }
  if (GST_VIDEO_META_TRANSFORM_IS_SCALE (type)) {
    const GstVideoMetaTransform *t = (const GstVideoMetaTransform *) data;
    gint ow = GST_VIDEO_INFO_WIDTH (t->out_info), oh = GST_VIDEO_INFO_HEIGHT (t->out_info);
    gdouble sx, sy;
    guint i, k;
    if (src->width <= 0 || src->height <= 0 || ow <= 0 || oh <= 0)
      return FALSE;
    sx = (gdouble) ow / src->width;
    sy = (gdouble) oh / src->height;
    dst = (UwMarkerMeta *) gst_buffer_add_meta (dest, UW_MARKER_META_INFO, NULL);
    if (!dst)
      return FALSE;
    copy_fields (dst, src);
    dst->width = ow;
    dst->height = oh;
    for (i = 0; i < dst->markers->len; i++) {
      UwMarker *mk = &g_array_index (dst->markers, UwMarker, i);
      /* Corners are continuous pixel coordinates (pixel centres at +0.5). */
      for (k = 0; k < 4; k++) {
        mk->corners[2 * k] = (gfloat) ((mk->corners[2 * k] + 0.5) * sx - 0.5);
        mk->corners[2 * k + 1] = (gfloat) ((mk->corners[2 * k + 1] + 0.5) * sy - 0.5);
      }
      mk->reprojection_error *= 0.5 * (sx + sy);
    }
    for (i = 0; i < dst->boards->len; i++)
      g_array_index (dst->boards, UwBoardPose, i).reprojection_error *= 0.5 * (sx + sy);
    if (dst->has_camera) {
      dst->camera_matrix[0] *= sx;
      dst->camera_matrix[2] = (dst->camera_matrix[2] + 0.5) * sx - 0.5;
      dst->camera_matrix[4] *= sy;
      dst->camera_matrix[5] = (dst->camera_matrix[5] + 0.5) * sy - 0.5;
    }
    return TRUE;
  }
  return FALSE;
}

const GstMetaInfo *
uw_marker_meta_get_info (void)
{
  static const GstMetaInfo *info = NULL;
  if (g_once_init_enter ((GstMetaInfo **) &info)) {
    const GstMetaInfo *mi = gst_meta_register (UW_MARKER_META_API_TYPE, "UwMarkerMeta",
        sizeof (UwMarkerMeta), uw_marker_meta_init, uw_marker_meta_free,
        uw_marker_meta_transform);
    g_once_init_leave ((GstMetaInfo **) &info, (GstMetaInfo *) mi);
  }
  return info;
}

UwMarkerMeta *
uw_buffer_add_marker_meta (GstBuffer *buffer, const gchar *detector, gint width, gint height)
{
  UwMarkerMeta *m;
  g_return_val_if_fail (GST_IS_BUFFER (buffer), NULL);
  m = (UwMarkerMeta *) gst_buffer_add_meta (buffer, UW_MARKER_META_INFO, NULL);
  if (!m)
    return NULL;
  m->detector = detector ? g_quark_from_string (detector) : 0;
  m->width = width;
  m->height = height;
  return m;
}

UwMarkerMeta *
uw_buffer_get_marker_meta (GstBuffer *buffer, const gchar *detector)
{
  gpointer state = NULL;
  GstMeta *meta;
  UwMarkerMeta *found = NULL;
  GQuark q = detector ? g_quark_try_string (detector) : 0;
  if (detector && !q)
    return NULL;
  while ((meta = gst_buffer_iterate_meta_filtered (buffer, &state, UW_MARKER_META_API_TYPE))) {
    UwMarkerMeta *m = (UwMarkerMeta *) meta;
    if (m->flags & UW_MARKER_META_FLAG_TRUTH)
      continue;
    if (!detector || m->detector == q)
      found = m;  /* keep the newest: metas are iterated oldest first */
  }
  return found;
}

UwMarkerMeta *
uw_buffer_get_truth_meta (GstBuffer *buffer)
{
  gpointer state = NULL;
  GstMeta *meta;
  while ((meta = gst_buffer_iterate_meta_filtered (buffer, &state, UW_MARKER_META_API_TYPE))) {
    UwMarkerMeta *m = (UwMarkerMeta *) meta;
    if (m->flags & UW_MARKER_META_FLAG_TRUTH)
      return m;
  }
  return NULL;
}

void
uw_marker_init (UwMarker *marker)
{
  memset (marker, 0, sizeof (*marker));
  marker->id = -1;
  marker->board_id = -1;
  marker->visible_fraction = 1.0f;
  marker->distance = -1.0f;
}

void
uw_marker_meta_add_marker (UwMarkerMeta *meta, const UwMarker *marker)
{
  g_array_append_vals (meta->markers, marker, 1);
}

guint
uw_marker_meta_n_markers (const UwMarkerMeta *meta)
{
  return meta->markers->len;
}

UwMarker *
uw_marker_meta_get_marker (UwMarkerMeta *meta, guint index)
{
  g_return_val_if_fail (index < meta->markers->len, NULL);
  return &g_array_index (meta->markers, UwMarker, index);
}

const gchar *
uw_marker_family (const UwMarker *marker)
{
  return g_quark_to_string (marker->family);
}

const gchar *
uw_marker_meta_detector (const UwMarkerMeta *meta)
{
  return g_quark_to_string (meta->detector);
}

void
uw_marker_get_corner (const UwMarker *marker, guint index, gfloat *x, gfloat *y)
{
  g_return_if_fail (index < 4);
  *x = marker->corners[2 * index];
  *y = marker->corners[2 * index + 1];
}

gboolean
uw_marker_get_pose (const UwMarker *marker, gdouble *rvec, gdouble *tvec)
{
  memcpy (rvec, marker->rvec, sizeof (marker->rvec));
  memcpy (tvec, marker->tvec, sizeof (marker->tvec));
  return marker->has_pose;
}

guint
uw_marker_meta_n_boards (const UwMarkerMeta *meta)
{
  return meta->boards->len;
}

UwBoardPose *
uw_marker_meta_get_board (UwMarkerMeta *meta, guint index)
{
  g_return_val_if_fail (index < meta->boards->len, NULL);
  return &g_array_index (meta->boards, UwBoardPose, index);
}

const gchar *
uw_board_pose_name (const UwBoardPose *board)
{
  return board->name ? g_quark_to_string (board->name) : NULL;
}

/* ----------------------------------------------------------------- timing */

GType
uw_timing_meta_api_get_type (void)
{
  static GType type = 0;
  /* No tags: every transform (including videoconvert's) may copy it. */
  static const gchar *tags[] = { NULL };
  if (g_once_init_enter (&type)) {
    GType t = gst_meta_api_type_register ("UwTimingMetaAPI", tags);
    g_once_init_leave (&type, t);
  }
  return type;
}

static gboolean
uw_timing_meta_init (GstMeta *meta, gpointer params, GstBuffer *buffer)
{
  ((UwTimingMeta *) meta)->entries = g_array_sized_new (FALSE, FALSE, sizeof (UwTiming), 8);
  return TRUE;
}

static void
uw_timing_meta_free (GstMeta *meta, GstBuffer *buffer)
{
  g_array_unref (((UwTimingMeta *) meta)->entries);
}

static gboolean
uw_timing_meta_transform (GstBuffer *dest, GstMeta *meta, GstBuffer *buffer,
    GQuark type, gpointer data)
{
  const UwTimingMeta *src = (const UwTimingMeta *) meta;
  UwTimingMeta *dst;
  if (!GST_META_TRANSFORM_IS_COPY (type) && !GST_VIDEO_META_TRANSFORM_IS_SCALE (type))
    return FALSE;
  dst = uw_buffer_get_timing_meta (dest);
  if (!dst)
    dst = (UwTimingMeta *) gst_buffer_add_meta (dest, uw_timing_meta_get_info (), NULL);
  if (!dst)
    return FALSE;
  g_array_append_vals (dst->entries, src->entries->data, src->entries->len);
  return TRUE;
}

const GstMetaInfo *
uw_timing_meta_get_info (void)
{
  static const GstMetaInfo *info = NULL;
  if (g_once_init_enter ((GstMetaInfo **) &info)) {
    const GstMetaInfo *mi = gst_meta_register (UW_TIMING_META_API_TYPE, "UwTimingMeta",
        sizeof (UwTimingMeta), uw_timing_meta_init, uw_timing_meta_free,
        uw_timing_meta_transform);
    g_once_init_leave ((GstMetaInfo **) &info, (GstMetaInfo *) mi);
  }
  return info;
}

UwTimingMeta *
uw_buffer_get_timing_meta (GstBuffer *buffer)
{
  return (UwTimingMeta *) gst_buffer_get_meta (buffer, UW_TIMING_META_API_TYPE);
}

void
uw_buffer_add_timing (GstBuffer *buffer, const gchar *element, guint64 time_us)
{
  UwTimingMeta *m = uw_buffer_get_timing_meta (buffer);
  UwTiming t;
  if (!m)
    m = (UwTimingMeta *) gst_buffer_add_meta (buffer, uw_timing_meta_get_info (), NULL);
  if (!m)
    return;
  t.element = g_quark_from_string (element);
  t.time_us = time_us;
  g_array_append_val (m->entries, t);
}

/* ---------------------------------------------------------- quads event */

GstEvent *
uw_marker_quads_event_new (const UwMarkerMeta *meta)
{
  GValue quads = G_VALUE_INIT, v = G_VALUE_INIT;
  GstStructure *s;
  guint i, k;
  gst_value_array_init (&quads, meta->markers->len * 8);
  g_value_init (&v, G_TYPE_DOUBLE);
  for (i = 0; i < meta->markers->len; i++) {
    const UwMarker *mk = &g_array_index (meta->markers, UwMarker, i);
    for (k = 0; k < 8; k++) {
      g_value_set_double (&v, mk->corners[k]);
      gst_value_array_append_value (&quads, &v);
    }
  }
  g_value_unset (&v);
  s = gst_structure_new (UW_MARKER_QUADS_EVENT_NAME,
      "detector", G_TYPE_STRING, uw_marker_meta_detector (meta),
      "frame", G_TYPE_UINT64, meta->frame,
      "width", G_TYPE_INT, meta->width, "height", G_TYPE_INT, meta->height, NULL);
  gst_structure_take_value (s, "quads", &quads);
  return gst_event_new_custom (GST_EVENT_CUSTOM_UPSTREAM, s);
}

gboolean
uw_marker_quads_event_parse (GstEvent *event, gint *width, gint *height, GArray *quads)
{
  const GstStructure *s;
  const GValue *arr;
  guint i, n;
  if (GST_EVENT_TYPE (event) != GST_EVENT_CUSTOM_UPSTREAM)
    return FALSE;
  s = gst_event_get_structure (event);
  if (!s || !gst_structure_has_name (s, UW_MARKER_QUADS_EVENT_NAME))
    return FALSE;
  if (width && !gst_structure_get_int (s, "width", width))
    return FALSE;
  if (height && !gst_structure_get_int (s, "height", height))
    return FALSE;
  arr = gst_structure_get_value (s, "quads");
  if (!arr || !GST_VALUE_HOLDS_ARRAY (arr))
    return FALSE;
  n = gst_value_array_get_size (arr);
  if (n % 8 != 0)
    return FALSE;
  if (quads) {
    g_array_set_size (quads, 0);
    for (i = 0; i < n; i++) {
      const GValue *e = gst_value_array_get_value (arr, i);
      gfloat f;
      if (!G_VALUE_HOLDS_DOUBLE (e))
        return FALSE;
      f = (gfloat) g_value_get_double (e);
      g_array_append_val (quads, f);
    }
  }
  return TRUE;
}

/* --------------------------------------------------------------- message */

static void
append_doubles (GstStructure *s, const gchar *field, const gdouble *vals, guint n)
{
  GValue arr = G_VALUE_INIT, v = G_VALUE_INIT;
  guint i;
  gst_value_array_init (&arr, n);
  g_value_init (&v, G_TYPE_DOUBLE);
  for (i = 0; i < n; i++) {
    g_value_set_double (&v, vals[i]);
    gst_value_array_append_value (&arr, &v);
  }
  g_value_unset (&v);
  gst_structure_take_value (s, field, &arr);
}

/* The unit quaternion (x, y, z, w) of a rotation vector (axis * angle, OpenCV's rvec). */
static void
quaternion_of_rvec (const gdouble *rvec, gdouble *q)
{
  gdouble angle = sqrt (rvec[0] * rvec[0] + rvec[1] * rvec[1] + rvec[2] * rvec[2]);
  gdouble s = angle > 1e-12 ? sin (0.5 * angle) / angle : 0.5; /* sin(a/2)/a -> 1/2 */
  q[0] = rvec[0] * s;
  q[1] = rvec[1] * s;
  q[2] = rvec[2] * s;
  q[3] = cos (0.5 * angle);
}

static void
append_pose (GstStructure *s, const gdouble *rvec, const gdouble *tvec)
{
  gdouble q[4];
  append_doubles (s, "rvec", rvec, 3);
  append_doubles (s, "tvec", tvec, 3);
  quaternion_of_rvec (rvec, q);
  append_doubles (s, "quaternion", q, 4);
}

GstStructure *
uw_marker_meta_to_structure (const UwMarkerMeta *meta, GstBuffer *buffer,
    const GstSegment *segment)
{
  GstClockTime ts = GST_BUFFER_PTS (buffer), stream_time = GST_CLOCK_TIME_NONE,
      running_time = GST_CLOCK_TIME_NONE;
  GValue list = G_VALUE_INIT, item = G_VALUE_INIT;
  GstStructure *s;
  guint i, k;

  if (!meta) {
    /* No detection on this buffer: the same message with an empty markers list. */
    s = gst_structure_new ("uw-markers",
        "timestamp", G_TYPE_UINT64, (guint64) ts, NULL);
    if (segment && segment->format == GST_FORMAT_TIME && GST_CLOCK_TIME_IS_VALID (ts)) {
      stream_time = gst_segment_to_stream_time (segment, GST_FORMAT_TIME, ts);
      running_time = gst_segment_to_running_time (segment, GST_FORMAT_TIME, ts);
    }
    gst_structure_set (s, "stream-time", G_TYPE_UINT64, (guint64) stream_time,
        "running-time", G_TYPE_UINT64, (guint64) running_time,
        "duration", G_TYPE_UINT64, (guint64) GST_BUFFER_DURATION (buffer),
        "frame", G_TYPE_UINT64, (guint64) 0, "detect-time-us", G_TYPE_UINT64, (guint64) 0,
        "detector", G_TYPE_STRING, "", "width", G_TYPE_INT, 0, "height", G_TYPE_INT, 0, NULL);
    g_value_init (&list, GST_TYPE_LIST);
    gst_structure_take_value (s, "markers", &list);
    return s;
  }
  if (segment && segment->format == GST_FORMAT_TIME && GST_CLOCK_TIME_IS_VALID (ts)) {
    stream_time = gst_segment_to_stream_time (segment, GST_FORMAT_TIME, ts);
    running_time = gst_segment_to_running_time (segment, GST_FORMAT_TIME, ts);
  }
  s = gst_structure_new ("uw-markers",
      "timestamp", G_TYPE_UINT64, (guint64) ts,
      "stream-time", G_TYPE_UINT64, (guint64) stream_time,
      "running-time", G_TYPE_UINT64, (guint64) running_time,
      "duration", G_TYPE_UINT64, (guint64) GST_BUFFER_DURATION (buffer),
      "frame", G_TYPE_UINT64, meta->frame,
      "detect-time-us", G_TYPE_UINT64, meta->detect_time_us,
      "detector", G_TYPE_STRING, uw_marker_meta_detector (meta),
      "width", G_TYPE_INT, meta->width, "height", G_TYPE_INT, meta->height, NULL);
  if (meta->flags & UW_MARKER_META_FLAG_TRUTH)
    gst_structure_set (s, "truth", G_TYPE_BOOLEAN, TRUE, NULL);

  g_value_init (&list, GST_TYPE_LIST);
  g_value_init (&item, GST_TYPE_STRUCTURE);
  for (i = 0; i < meta->markers->len; i++) {
    const UwMarker *mk = &g_array_index (meta->markers, UwMarker, i);
    gdouble corners[8];
    GstStructure *ms = gst_structure_new ("marker",
        "id", G_TYPE_INT, mk->id,
        "family", G_TYPE_STRING, uw_marker_family (mk),
        "hamming", G_TYPE_INT, mk->hamming,
        "confidence", G_TYPE_DOUBLE, (gdouble) mk->confidence, NULL);
    for (k = 0; k < 8; k++)
      corners[k] = mk->corners[k];
    append_doubles (ms, "corners", corners, 8);
    if (mk->has_pose) {
      append_pose (ms, mk->rvec, mk->tvec);
      gst_structure_set (ms, "reprojection-error", G_TYPE_DOUBLE, mk->reprojection_error,
          "board", G_TYPE_INT, mk->board_id, NULL);
    }
    if (mk->flags & UW_MARKER_FLAG_TRACKED)
      gst_structure_set (ms, "tracked", G_TYPE_BOOLEAN, TRUE, NULL);
    if (mk->flags & UW_MARKER_FLAG_RECOVERED)
      gst_structure_set (ms, "recovered", G_TYPE_BOOLEAN, TRUE, NULL);
    if (mk->flags & UW_MARKER_FLAG_OCCLUDED)
      gst_structure_set (ms, "occluded", G_TYPE_BOOLEAN, TRUE, NULL);
    if (meta->flags & UW_MARKER_META_FLAG_TRUTH)
      gst_structure_set (ms, "visible-fraction", G_TYPE_DOUBLE, (gdouble) mk->visible_fraction,
          "distance", G_TYPE_DOUBLE, (gdouble) mk->distance, NULL);
    g_value_take_boxed (&item, ms);
    gst_value_list_append_value (&list, &item);
  }
  gst_structure_take_value (s, "markers", &list);

  if (meta->boards->len > 0) {
    GValue blist = G_VALUE_INIT;
    g_value_init (&blist, GST_TYPE_LIST);
    for (i = 0; i < meta->boards->len; i++) {
      const UwBoardPose *b = &g_array_index (meta->boards, UwBoardPose, i);
      GstStructure *bs = gst_structure_new ("board", "id", G_TYPE_INT, b->id,
          "markers", G_TYPE_INT, b->n_markers,
          "reprojection-error", G_TYPE_DOUBLE, b->reprojection_error, NULL);
      if (b->name)
        gst_structure_set (bs, "name", G_TYPE_STRING, g_quark_to_string (b->name), NULL);
      append_pose (bs, b->rvec, b->tvec);
      g_value_take_boxed (&item, bs);
      gst_value_list_append_value (&blist, &item);
    }
    gst_structure_take_value (s, "boards", &blist);
  }
  g_value_unset (&item);
  return s;
}
