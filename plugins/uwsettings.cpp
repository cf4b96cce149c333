#include "uwsettings.h"

#include <cstring>

#include "uwcommon.h"

namespace uw {
namespace detail {

namespace {

GQuark table_quark() {
  static GQuark q = g_quark_from_static_string("uw-settings-table");
  return q;
}

const ClassTable *table_of(GParamSpec *pspec) {
  return static_cast<const ClassTable *>(g_type_get_qdata(pspec->owner_type, table_quark()));
}

gint64 read_int(const void *field, std::size_t size, bool is_signed) {
  switch (size) {
    case 1: return is_signed ? (gint64) *(const gint8 *) field : (gint64) *(const guint8 *) field;
    case 2: return is_signed ? (gint64) *(const gint16 *) field : (gint64) *(const guint16 *) field;
    case 4: return is_signed ? (gint64) *(const gint32 *) field : (gint64) *(const guint32 *) field;
    default: return *(const gint64 *) field;
  }
}

void write_int(void *field, std::size_t size, gint64 v) {
  switch (size) {
    case 1: *(guint8 *) field = (guint8) v; break;
    case 2: *(guint16 *) field = (guint16) v; break;
    case 4: *(guint32 *) field = (guint32) v; break;
    default: *(gint64 *) field = v; break;
  }
}

GParamSpec *make_spec(const Row &r, const void *defaults) {
  const void *d = static_cast<const char *>(defaults) + r.offset;
  switch (r.kind) {
    case Kind::Int:
      return g_param_spec_int(r.name, r.nick, r.blurb, (gint) r.min, (gint) r.max, (gint) read_int(d, r.size, true), r.flags);
    case Kind::UInt:
      return g_param_spec_uint(r.name, r.nick, r.blurb, (guint) r.min, (guint) r.max,
                               (guint) read_int(d, r.size, false), r.flags);
    case Kind::Int64:
      return g_param_spec_int64(r.name, r.nick, r.blurb, (gint64) r.min, (gint64) r.max, *(const gint64 *) d, r.flags);
    case Kind::UInt64:
      return g_param_spec_uint64(r.name, r.nick, r.blurb, (guint64) r.min,
                                 r.max >= 18446744073709551615.0 ? G_MAXUINT64 : (guint64) r.max,
                                 *(const guint64 *) d, r.flags);
    case Kind::Double:
      return g_param_spec_double(r.name, r.nick, r.blurb, r.min, r.max, *(const double *) d, r.flags);
    case Kind::Float:
      return g_param_spec_double(r.name, r.nick, r.blurb, r.min, r.max, *(const float *) d, r.flags);
    case Kind::Bool:
      return g_param_spec_boolean(r.name, r.nick, r.blurb, *(const bool *) d, r.flags);
    case Kind::String:
      return g_param_spec_string(r.name, r.nick, r.blurb, static_cast<const std::string *>(d)->c_str(), r.flags);
    case Kind::Enum:
      return g_param_spec_enum(r.name, r.nick, r.blurb, r.type(), (gint) read_int(d, r.size, r.is_signed), r.flags);
    case Kind::Flags:
      return g_param_spec_flags(r.name, r.nick, r.blurb, r.type(), (guint) read_int(d, r.size, false), r.flags);
    case Kind::Choice:
      return g_param_spec_enum(r.name, r.nick, r.blurb, r.type(),
                               uw_enum_value(r.type(), *static_cast<const std::string *>(d), 0), r.flags);
    case Kind::Doubles:
      return gst_param_spec_array(r.name, r.nick, r.blurb,
          g_param_spec_double(r.item_name, r.item_nick, r.item_blurb, -G_MAXDOUBLE, G_MAXDOUBLE, 0, G_PARAM_READWRITE),
          r.flags);
  }
  return nullptr;
}

void set_field(const Row &r, void *f, const GValue *v) {
  switch (r.kind) {
    case Kind::Int: write_int(f, r.size, g_value_get_int(v)); break;
    case Kind::UInt: write_int(f, r.size, g_value_get_uint(v)); break;
    case Kind::Int64: *(gint64 *) f = g_value_get_int64(v); break;
    case Kind::UInt64: *(guint64 *) f = g_value_get_uint64(v); break;
    case Kind::Double: *(double *) f = g_value_get_double(v); break;
    case Kind::Float: *(float *) f = (float) g_value_get_double(v); break;
    case Kind::Bool: *(bool *) f = g_value_get_boolean(v); break;
    case Kind::String: {
      const gchar *s = g_value_get_string(v);
      *static_cast<std::string *>(f) = s ? s : "";
      break;
    }
    case Kind::Enum: write_int(f, r.size, g_value_get_enum(v)); break;
    case Kind::Flags: write_int(f, r.size, g_value_get_flags(v)); break;
    case Kind::Doubles: *static_cast<std::vector<double> *>(f) = uw_value_array_doubles(v); break;
    case Kind::Choice: {
      const char *nick = uw_enum_nick(r.type(), g_value_get_enum(v));
      *static_cast<std::string *>(f) = nick ? nick : "";
      break;
    }
  }
}

/* @r's field from the settings @from to @to. */
void copy_field(const Row &r, const void *from, void *to) {
  const void *a = static_cast<const char *>(from) + r.offset;
  void *b = static_cast<char *>(to) + r.offset;
  switch (r.kind) {
    case Kind::String:
    case Kind::Choice: *static_cast<std::string *>(b) = *static_cast<const std::string *>(a); break;
    case Kind::Doubles: *static_cast<std::vector<double> *>(b) = *static_cast<const std::vector<double> *>(a); break;
    default: std::memcpy(b, a, r.size); break;  /* numbers, booleans, enums, flags */
  }
}

void get_value(const Row &r, const void *f, GValue *v) {
  switch (r.kind) {
    case Kind::Int: g_value_set_int(v, (gint) read_int(f, r.size, r.is_signed)); break;
    case Kind::UInt: g_value_set_uint(v, (guint) read_int(f, r.size, false)); break;
    case Kind::Int64: g_value_set_int64(v, *(const gint64 *) f); break;
    case Kind::UInt64: g_value_set_uint64(v, *(const guint64 *) f); break;
    case Kind::Double: g_value_set_double(v, *(const double *) f); break;
    case Kind::Float: g_value_set_double(v, *(const float *) f); break;
    case Kind::Bool: g_value_set_boolean(v, *(const bool *) f); break;
    case Kind::String: g_value_set_string(v, static_cast<const std::string *>(f)->c_str()); break;
    case Kind::Enum: g_value_set_enum(v, (gint) read_int(f, r.size, r.is_signed)); break;
    case Kind::Flags: g_value_set_flags(v, (guint) read_int(f, r.size, false)); break;
    case Kind::Doubles: uw_value_array_set_doubles(v, *static_cast<const std::vector<double> *>(f)); break;
    case Kind::Choice: g_value_set_enum(v, uw_enum_value(r.type(), *static_cast<const std::string *>(f), 0)); break;
  }
}

/* Whether @flags let the property change now (object lock held). */
bool changeable_now(GObject *object, GParamFlags flags) {
  if (!GST_IS_ELEMENT(object) || (flags & GST_PARAM_MUTABLE_PLAYING)) return true;
  GstElement *e = GST_ELEMENT(object);
  const GstState state = MAX(GST_STATE(e), GST_STATE_NEXT(e));
  if (flags & GST_PARAM_MUTABLE_PAUSED) return state <= GST_STATE_PAUSED;
  if (flags & GST_PARAM_MUTABLE_READY) return state <= GST_STATE_READY;
  return true;  /* no GST_PARAM_MUTABLE_* flag: any time */
}

void set_property(GObject *object, guint id, const GValue *value, GParamSpec *pspec) {
  const ClassTable *t = table_of(pspec);
  if (!t || id == 0 || id > t->rows->size()) {
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, id, pspec);
    return;
  }
  const Row &r = (*t->rows)[id - 1];
  GST_OBJECT_LOCK(object);
  if (!changeable_now(object, r.flags)) {
    const GstState state = GST_STATE(GST_ELEMENT(object));
    GST_OBJECT_UNLOCK(object);
    g_warning("%s: property '%s' is changeable only in %s; not changed in state %s", GST_OBJECT_NAME(object),
              r.name, (r.flags & GST_PARAM_MUTABLE_PAUSED) ? "NULL, READY or PAUSED" : "NULL or READY",
              gst_element_state_get_name(state));
    return;
  }
  set_field(r, static_cast<char *>(t->value_of(object)) + r.offset, value);
  *t->changed_of(object) |= r.group;
  *t->given_of(object) |= G_GUINT64_CONSTANT(1) << (id - 1);
  GST_OBJECT_UNLOCK(object);
  if (t->on_set) t->on_set(object, r.group);
}

void get_property(GObject *object, guint id, GValue *value, GParamSpec *pspec) {
  const ClassTable *t = table_of(pspec);
  if (!t || id == 0 || id > t->rows->size()) {
    G_OBJECT_WARN_INVALID_PROPERTY_ID(object, id, pspec);
    return;
  }
  const Row &r = (*t->rows)[id - 1];
  GST_OBJECT_LOCK(object);
  if (t->get_resolved)
    t->get_resolved(object, r, value);
  else
    get_field(r, t->value_of(object), value);
  GST_OBJECT_UNLOCK(object);
}

}  // namespace

void get_field(const Row &r, const void *s, GValue *v) {
  get_value(r, static_cast<const char *>(s) + r.offset, v);
}

bool has_presets(const std::vector<Row> &rows) {
  for (const Row &r : rows)
    if (r.apply) return true;
  return false;
}

void resolve(const std::vector<Row> &rows, const void *given, guint64 given_rows, void *out) {
  auto was_given = [given_rows](std::size_t i) { return (given_rows >> i) & 1u; };
  for (std::size_t i = 0; i < rows.size(); i++) {
    if (!rows[i].apply) continue;
    if (was_given(i)) copy_field(rows[i], given, out);  /* an earlier preset may have chosen another */
    rows[i].apply(out);
  }
  for (std::size_t i = 0; i < rows.size(); i++)
    if (was_given(i)) copy_field(rows[i], given, out);
}

void install(GObjectClass *klass, ClassTable *table) {
  g_type_set_qdata(G_TYPE_FROM_CLASS(klass), table_quark(), table);
  klass->set_property = set_property;
  klass->get_property = get_property;
  for (std::size_t i = 0; i < table->rows->size(); i++)
    g_object_class_install_property(klass, (guint) i + 1, make_spec((*table->rows)[i], table->defaults));
}

}  // namespace detail
}  // namespace uw
