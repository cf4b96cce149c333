"""The one property-table format of docs/*.md (docs/errors.md, "Property tables"), read and
written from the elements' GParamSpecs.

    ## Properties

    | property | type, range | default | meaning |
    |---|---|---|---|
    | `window` | int, 1 – 255; playing, controllable | 3 | side of the square window ... |

Run as a script (`/usr/bin/python3 tests/python/proptable.py ELEMENT`, plugin path set as
`./uwar env` does) to print the table of an element's current properties, meanings from
the blurbs, to start a page with.
"""
import math
import re
import sys

import gi

gi.require_version("Gst", "1.0")
from gi.repository import GObject, Gst  # noqa: E402

HEADER = "| property | type, range | default | meaning |"
RULE = "|---|---|---|---|"
DASH = " – "

_INT_TYPES = {GObject.TYPE_INT: "int", GObject.TYPE_UINT: "uint", GObject.TYPE_INT64: "int64",
              GObject.TYPE_UINT64: "uint64", GObject.TYPE_LONG: "long", GObject.TYPE_ULONG: "ulong"}
_FLOAT_TYPES = {GObject.TYPE_DOUBLE: "double", GObject.TYPE_FLOAT: "float"}


def own_properties(element):
    """The properties uwar declares (owner type Uw*), in declaration order."""
    return [p for p in element.list_properties() if GObject.type_name(p.owner_type).startswith("Uw")]


def number(x):
    if isinstance(x, float):
        if x == sys.float_info.max:
            return "max"
        if x == -sys.float_info.max:
            return "-max"
        if x == int(x) and abs(x) < 1e15:
            return "%.1f" % x if abs(x) < 1e6 else "%g" % x
        return "%.10g" % x
    return str(x)


def flag_words(pspec):
    words = []
    if not pspec.flags & GObject.ParamFlags.WRITABLE:
        words.append("read-only")
    if pspec.flags & Gst.PARAM_MUTABLE_PLAYING:
        words.append("playing")
    elif pspec.flags & Gst.PARAM_MUTABLE_PAUSED:
        words.append("paused")
    elif pspec.flags & Gst.PARAM_MUTABLE_READY:
        words.append("ready")
    if pspec.flags & Gst.PARAM_CONTROLLABLE:
        words.append("controllable")
    return words


def enum_nicks(pspec):
    gtype = pspec.value_type
    if GObject.type_is_a(gtype, GObject.TYPE_ENUM) or GObject.type_is_a(gtype, GObject.TYPE_FLAGS):
        return [nick_of(v) for _, v in sorted(enum_values(pspec).items())]
    return []


def nick_of(v):
    return v.value_nick if hasattr(v, "value_nick") else v.first_value_nick


def enum_values(pspec):
    """{int: value} of an enum or flags property (the Python class of its default)."""
    cls = type(pspec.default_value)
    return cls.__enum_values__ if hasattr(cls, "__enum_values__") else cls.__flags_values__


def type_cell(pspec):
    t = pspec.value_type
    if t in _INT_TYPES or t in _FLOAT_TYPES:
        kind = _INT_TYPES.get(t) or _FLOAT_TYPES[t]
        s = f"{kind}, {number(pspec.minimum)}{DASH}{number(pspec.maximum)}"
    elif t == GObject.TYPE_BOOLEAN:
        s = "boolean"
    elif t == GObject.TYPE_STRING:
        s = "string"
    elif GObject.type_is_a(t, GObject.TYPE_ENUM):
        s = "enum: " + ", ".join(enum_nicks(pspec))
    elif GObject.type_is_a(t, GObject.TYPE_FLAGS):
        s = "flags: " + ", ".join(enum_nicks(pspec))
    elif t == Gst.ValueArray.__gtype__:
        s = "array"  # GstValueArray: <x, y, z> (its element spec is not visible from Python)
    else:
        s = GObject.type_name(t)
    words = flag_words(pspec)
    return s + ("; " + ", ".join(words) if words else "")


def value_text(pspec, value):
    """A value as the docs write it (and gst-launch takes it)."""
    t = pspec.value_type
    if t == GObject.TYPE_BOOLEAN:
        return "true" if value else "false"
    if t == GObject.TYPE_STRING:
        return '""' if not value else value
    if GObject.type_is_a(t, GObject.TYPE_ENUM):
        return value.value_nick
    if GObject.type_is_a(t, GObject.TYPE_FLAGS):
        nicks = [nick_of(v) for k, v in sorted(enum_values(pspec).items())
                 if k and (int(value) & k) == k]
        return "+".join(nicks) if nicks else "none"
    if t == Gst.ValueArray.__gtype__:
        return "<" + ", ".join(number(float(x)) for x in value) + ">"
    return number(value)


def default_cell(element, pspec):
    if pspec.value_type == Gst.ValueArray.__gtype__:  # no default in the spec: a new element's
        return value_text(pspec, element.get_property(pspec.name))
    return value_text(pspec, pspec.default_value)


def row(element, pspec, meaning):
    return f"| `{pspec.name}` | {type_cell(pspec)} | {default_cell(element, pspec)} | {meaning} |"


def split_row(line):
    cells = [c.strip() for c in line.strip().strip("|").split("|")]
    return cells


def parse_page(text):
    """{property: (type cell, default cell, meaning)} from the page's `## Properties` table.
    Raises ValueError naming what is wrong with the page's format."""
    lines = text.splitlines()
    try:
        start = lines.index("## Properties")
    except ValueError:
        raise ValueError("no '## Properties' section")
    i = start + 1
    while i < len(lines) and not lines[i].startswith("|"):
        if lines[i].startswith("## "):
            raise ValueError("'## Properties' has no table")
        i += 1
    if i >= len(lines) or lines[i].strip() != HEADER:
        raise ValueError(f"the table's header is not '{HEADER}'")
    if i + 1 >= len(lines) or lines[i + 1].strip() != RULE:
        raise ValueError(f"the header is not followed by '{RULE}'")
    rows = {}
    for n, line in enumerate(lines[i + 2:], i + 3):
        if not line.startswith("|"):
            break
        cells = split_row(line)
        if len(cells) != 4:
            raise ValueError(f"line {n}: {len(cells)} cells, expected 4")
        name = cells[0].strip("`")
        if name == "(none)":
            continue
        if not re.fullmatch(r"[a-z][a-z0-9-]*", name):
            raise ValueError(f"line {n}: '{cells[0]}' is not one property name")
        if name in rows:
            raise ValueError(f"line {n}: '{name}' twice")
        rows[name] = (cells[1], cells[2].strip("`"), cells[3])
    return rows


def main(argv):
    Gst.init(None)
    for name in argv[1:]:
        e = Gst.ElementFactory.make(name)
        print(HEADER)
        print(RULE)
        for p in own_properties(e):
            print(row(e, p, p.blurb))


if __name__ == "__main__":
    main(sys.argv)
