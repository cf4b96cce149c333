/* uwsettings: an element's settings declared once, as a table.
 *
 * An element keeps its settings in a plain struct whose default member initialisers are the
 * properties' defaults, and declares every property once, as a row naming the struct's field:
 *
 *   struct Settings { double sigma = 0.4; int window = 3; };
 *   const uw::Table<Settings> &table() {
 *     static const auto &t = *new uw::Table<Settings>{
 *         uw::number("sigma", "Sigma", "Standard deviation ...", &Settings::sigma, 0.0, 50.0, flags),
 *         uw::number("window", "Window", "Side ...", &Settings::window, 1, 255, flags),
 *     };
 *     return t;
 *   }
 *   ... class_init: uw::install(gobject_class, table(), [](GObject *o) { return &UW_X(o)->p->settings; });
 *
 * install() makes the GParamSpecs (type from the field, range and flags from the row, default
 * from a default-constructed struct, so the property's default and the initial value cannot
 * disagree) and the class's get_property/set_property: under the object lock, nothing else.
 * Rows: number (int, unsigned, gint64, guint64, double, float; float fields are double
 * properties), boolean, string (std::string; NULL is ""), enumeration and flag_set (a
 * GEnum/GFlags type over an integer or enum field, or an enum over a std::string field that
 * holds the value's nick), doubles (std::vector<double> as a GstValueArray, `<1.0, 2.0>` in
 * gst-launch), read_only (any of these, not writable).
 *
 * Presets: a row made with preset<apply>(row) is a preset (a recording site, a target) whose
 * value stands for other settings' values: apply(s) overlays them on s from its field. What a
 * user set explicitly wins over every preset, whatever the order of the sets: the table
 * tracks which rows were set (Settings::given), and the settings in force are resolved as
 * the given values, then each preset row in table order (its own field first put back to its
 * given value when it was set, so an earlier preset may choose a later one), then every row
 * that was set, put back to its given value. get_property returns the resolved value (the
 * preset's until the property is set) and copy() hands the element the resolved settings.
 *
 * The element reads its settings only through uw::Settings<S>::copy(): one copy per frame (or
 * per start), taken under the object lock, so a frame never sees half of a change. A row may
 * name a group (a bit); copy() tells which groups changed since the last copy (every group
 * before the first), for elements that rebuild something only when its settings changed.
 *
 * A property whose flags do not make it changeable in the element's state (no
 * GST_PARAM_MUTABLE_PLAYING while PAUSED or PLAYING, ...; rows with no GST_PARAM_MUTABLE_*
 * flag may change at any time) is refused with a warning and keeps its value, as
 * gst-inspect's "changeable only in NULL or READY state" promises: the value read back is
 * always the one in use.
 *
 * C++ state: GObject runs no constructor. Every element keeps its C++ members in one struct
 * behind one pointer (`Private *p`, or in the instance-private area of a base class), made
 * with `new` in init and deleted in finalize; its streaming state (a `State` member) is put
 * back to a new one with uw::reset() in stop.
 */
#pragma once

#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <new>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <gst/gst.h>

namespace uw {

/* The settings of one element instance (or one class level of it): the value the properties
 * read and write, under the object lock. */
template <typename S>
struct Settings {
  S value{};              /* as given: each row's field holds the value last set, or its default */
  unsigned changed = ~0u; /* groups changed since the last copy */
  guint64 given = 0;      /* rows set explicitly (bit i: row i of the table) */

  /* The settings for this frame (or run), under the object lock, presets resolved; returns
   * the groups that changed since the last copy. Throws what a preset's apply throws (the
   * lock released, nothing marked copied). */
  unsigned copy(gpointer object, S &out) {
    GST_OBJECT_LOCK(object);
    unsigned c;
    try {
      c = copy_locked(out);
    } catch (...) {
      GST_OBJECT_UNLOCK(object);
      throw;
    }
    GST_OBJECT_UNLOCK(object);
    return c;
  }
  /* The same, when the caller holds the object lock. */
  unsigned copy_locked(S &out);
  /* Marks @groups as changed (e.g. at start, so that everything is rebuilt). */
  void touch(gpointer object, unsigned groups = ~0u) {
    GST_OBJECT_LOCK(object);
    changed |= groups;
    GST_OBJECT_UNLOCK(object);
  }
};

/* Puts @x back to a default-constructed one (its destructor frees what it held). */
template <typename T>
void reset(T &x) {
  x.~T();
  new (&x) T();
}

enum class Kind { Int, UInt, Int64, UInt64, Double, Float, Bool, String, Enum, Flags, Doubles, Choice };

/* One property: a row of an element's table. Made by the functions below, which check the
 * field's type against the property's at compile time. */
struct Row {
  const char *name, *nick, *blurb;
  GParamFlags flags;
  Kind kind;
  std::size_t offset;     /* of the field in the settings struct */
  std::size_t size;       /* of the field (integers and enums of any width) */
  bool is_signed = true;  /* integer and enum fields */
  double min = 0, max = 0;
  GType (*type)() = nullptr;                     /* enums and flags */
  const char *item_name = nullptr, *item_nick = nullptr, *item_blurb = nullptr; /* doubles' items */
  unsigned group = 0;
  void (*apply)(void *settings) = nullptr;       /* a preset: overlays other fields from this one */
};

/* An element's properties, in installation order; S is its settings struct. */
template <typename S>
struct Table {
  std::vector<Row> rows;
  Table(std::initializer_list<Row> r) : rows(r) {}
  explicit Table(std::vector<Row> r) : rows(std::move(r)) {}
};

/* At most this many rows a table (one bit each in Settings::given). */
constexpr std::size_t kMaxRows = 64;

template <typename T>
struct Identity {
  using type = T;
};

namespace detail {

template <typename S, typename T>
std::size_t offset_of(T S::*field) {
  alignas(S) static unsigned char storage[sizeof(S)];  /* no S is constructed */
  const S *probe = reinterpret_cast<const S *>(storage);
  return reinterpret_cast<const unsigned char *>(&(probe->*field)) - storage;
}

template <typename S, typename O, typename T>
std::size_t offset_of(O S::*outer, T O::*inner) {
  return offset_of(outer) + offset_of(inner);
}

template <typename T>
constexpr Kind number_kind() {
  using U = std::remove_cv_t<T>;
  static_assert(std::is_arithmetic_v<U> && !std::is_same_v<U, bool>, "number(): an int, unsigned, "
                "gint64, guint64, double or float field");
  if constexpr (std::is_same_v<U, double>) return Kind::Double;
  else if constexpr (std::is_same_v<U, float>) return Kind::Float;
  else if constexpr (sizeof(U) == 8) return std::is_signed_v<U> ? Kind::Int64 : Kind::UInt64;
  else return std::is_signed_v<U> ? Kind::Int : Kind::UInt;
}

inline Row row(const char *name, const char *nick, const char *blurb, GParamFlags flags, Kind kind,
               std::size_t offset, std::size_t size) {
  Row r{};
  r.name = name;
  r.nick = nick;
  r.blurb = blurb;
  r.flags = flags;
  r.kind = kind;
  r.offset = offset;
  r.size = size;
  return r;
}

/* The class's table, settings accessor and change hook, for the generic get/set. */
struct ClassTable {
  const std::vector<Row> *rows;
  const void *defaults;                   /* a default-constructed S */
  void *(*value_of)(GObject *);           /* the instance's S (its Settings<S>::value) */
  unsigned *(*changed_of)(GObject *);     /* its Settings<S>::changed */
  guint64 *(*given_of)(GObject *);        /* its Settings<S>::given */
  void (*on_set)(GObject *, unsigned group);
  /* Tables with presets: @row's resolved value into @v (object lock held). */
  void (*get_resolved)(GObject *, const Row &row, GValue *v);
};

void install(GObjectClass *klass, ClassTable *table);

/* Whether @rows hold a preset. */
bool has_presets(const std::vector<Row> &rows);
/* Presets and given values over @out, which holds a copy of the given values @given (see
 * "Presets" above); throws what an apply throws. */
void resolve(const std::vector<Row> &rows, const void *given, guint64 given_rows, void *out);
/* @row's field of the settings @s into @v. */
void get_field(const Row &row, const void *s, GValue *v);

/* The table installed for S, when it has presets (resolved by copy() and get_property). */
template <typename S>
struct Presets {
  static inline const std::vector<Row> *rows = nullptr;
};

template <typename F>
struct PresetArg;
template <typename S>
struct PresetArg<void (*)(S &)> {
  using type = S;
};

}  // namespace detail

/* Rows. The field is `&S::member`, or `&S::outer, &O::member` for a member of a member. */
template <typename S, typename T, typename B, typename C>
Row number(const char *name, const char *nick, const char *blurb, T S::*field, B min, C max, GParamFlags flags) {
  Row r = detail::row(name, nick, blurb, flags, detail::number_kind<T>(), detail::offset_of(field), sizeof(T));
  r.min = (double) min;
  r.max = (double) max;
  r.is_signed = std::is_signed_v<T>;
  return r;
}
template <typename S, typename O, typename T, typename B, typename C>
Row number(const char *name, const char *nick, const char *blurb, O S::*outer, T O::*field, B min, C max,
           GParamFlags flags) {
  Row r = detail::row(name, nick, blurb, flags, detail::number_kind<T>(), detail::offset_of(outer, field), sizeof(T));
  r.min = (double) min;
  r.max = (double) max;
  r.is_signed = std::is_signed_v<T>;
  return r;
}

template <typename S>
Row boolean(const char *name, const char *nick, const char *blurb, bool S::*field, GParamFlags flags) {
  return detail::row(name, nick, blurb, flags, Kind::Bool, detail::offset_of(field), sizeof(bool));
}
template <typename S, typename O>
Row boolean(const char *name, const char *nick, const char *blurb, O S::*outer, bool O::*field, GParamFlags flags) {
  return detail::row(name, nick, blurb, flags, Kind::Bool, detail::offset_of(outer, field), sizeof(bool));
}

template <typename S>
Row string(const char *name, const char *nick, const char *blurb, std::string S::*field, GParamFlags flags) {
  return detail::row(name, nick, blurb, flags, Kind::String, detail::offset_of(field), sizeof(std::string));
}
template <typename S, typename O>
Row string(const char *name, const char *nick, const char *blurb, O S::*outer, std::string O::*field,
           GParamFlags flags) {
  return detail::row(name, nick, blurb, flags, Kind::String, detail::offset_of(outer, field), sizeof(std::string));
}

/* An enum (or flags, flag_set) property over an integer or C enum field. */
template <typename S, typename T>
Row enumeration(const char *name, const char *nick, const char *blurb, T S::*field, GType (*type)(),
                GParamFlags flags) {
  static_assert(std::is_integral_v<T> || std::is_enum_v<T>, "enumeration(): an integer or enum field");
  Row r = detail::row(name, nick, blurb, flags, Kind::Enum, detail::offset_of(field), sizeof(T));
  r.type = type;
  return r;
}
template <typename S, typename O, typename T>
Row enumeration(const char *name, const char *nick, const char *blurb, O S::*outer, T O::*field,
                GType (*type)(), GParamFlags flags) {
  static_assert(std::is_integral_v<T> || std::is_enum_v<T>, "enumeration(): an integer or enum field");
  Row r = detail::row(name, nick, blurb, flags, Kind::Enum, detail::offset_of(outer, field), sizeof(T));
  r.type = type;
  return r;
}
/* An enum property over a std::string field holding the value's nick (a choice kept by name,
 * as the library takes it); the default is the default's value (the type's first value when
 * the default names none). */
template <typename S>
Row enumeration(const char *name, const char *nick, const char *blurb, std::string S::*field, GType (*type)(),
                GParamFlags flags) {
  Row r = detail::row(name, nick, blurb, flags, Kind::Choice, detail::offset_of(field), sizeof(std::string));
  r.type = type;
  return r;
}
template <typename S, typename O>
Row enumeration(const char *name, const char *nick, const char *blurb, O S::*outer, std::string O::*field,
                GType (*type)(), GParamFlags flags) {
  Row r = detail::row(name, nick, blurb, flags, Kind::Choice, detail::offset_of(outer, field), sizeof(std::string));
  r.type = type;
  return r;
}
template <typename S, typename T>
Row flag_set(const char *name, const char *nick, const char *blurb, T S::*field, GType (*type)(),
             GParamFlags flags) {
  static_assert(std::is_integral_v<T> && std::is_unsigned_v<T>, "flag_set(): an unsigned field");
  Row r = detail::row(name, nick, blurb, flags, Kind::Flags, detail::offset_of(field), sizeof(T));
  r.type = type;
  return r;
}

/* A GstValueArray of doubles over a std::vector<double>; the items' spec is a double
 * -max..max (@item_name, @item_nick, @item_blurb). */
template <typename S>
Row doubles(const char *name, const char *nick, const char *blurb, std::vector<double> S::*field,
            const char *item_name, const char *item_nick, const char *item_blurb, GParamFlags flags) {
  Row r = detail::row(name, nick, blurb, flags, Kind::Doubles, detail::offset_of(field), sizeof(std::vector<double>));
  r.item_name = item_name;
  r.item_nick = item_nick;
  r.item_blurb = item_blurb;
  return r;
}

/* Any row, read-only (its flags lose G_PARAM_WRITABLE). */
inline Row read_only(Row r) {
  r.flags = (GParamFlags) (r.flags & ~G_PARAM_WRITABLE);
  return r;
}
/* Any row, in @group: setting it marks the group changed (see Settings::copy). */
inline Row in_group(unsigned group, Row r) {
  r.group = group;
  return r;
}
/* Any row, as a preset: @Apply, a `void (S &)` function, overlays the settings the row's
 * value stands for (see "Presets" above); it may throw (uwar::Error for a bad name), which
 * copy() passes on and get_property answers with the given values. */
template <auto Apply>
Row preset(Row r) {
  using S = typename detail::PresetArg<decltype(Apply)>::type;
  r.apply = [](void *s) { Apply(*static_cast<S *>(s)); };
  return r;
}

template <typename S>
unsigned Settings<S>::copy_locked(S &out) {
  if (const std::vector<Row> *rows = detail::Presets<S>::rows) {
    S r = value;
    detail::resolve(*rows, &value, given, &r);
    out = std::move(r);
  } else {
    out = value;
  }
  const unsigned c = changed;
  changed = 0;
  return c;
}

/* Installs @rows as @klass's properties (ids 1..N in table order) and sets its get_property
 * and set_property. @settings_of gives an instance's Settings<S>; @on_set, when given, runs
 * after every accepted set, without the lock (e.g. to tell a base class to rebuild). A class
 * and its subclass may each install a table: GObject calls the class that owns the property. */
template <typename S>
void install(GObjectClass *klass, const Table<S> &table,
             typename Identity<Settings<S> *(*)(GObject *)>::type settings_of,
             void (*on_set)(GObject *, unsigned group) = nullptr) {
  /* One per class, never freed (classes are never finalised). */
  static Settings<S> *(*accessor)(GObject *) = nullptr;
  g_assert(!accessor || accessor == settings_of);  /* one accessor per settings type */
  g_assert(table.rows.size() <= kMaxRows);
  accessor = settings_of;
  auto *t = new detail::ClassTable{
      &table.rows, new S(), [](GObject *o) -> void * { return &accessor(o)->value; },
      [](GObject *o) -> unsigned * { return &accessor(o)->changed; },
      [](GObject *o) -> guint64 * { return &accessor(o)->given; }, on_set, nullptr};
  if (detail::has_presets(table.rows)) {
    detail::Presets<S>::rows = &table.rows;
    t->get_resolved = [](GObject *o, const Row &row, GValue *v) {
      const Settings<S> &s = *accessor(o);
      S r = s.value;
      try {
        detail::resolve(*detail::Presets<S>::rows, &s.value, s.given, &r);
      } catch (...) {  /* a preset refused its value: what was given (start says why) */
        r = s.value;
      }
      detail::get_field(row, &r, v);
    };
  }
  detail::install(klass, t);
}

}  // namespace uw
