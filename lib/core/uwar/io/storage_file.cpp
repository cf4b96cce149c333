#include "uwar/io/storage_file.hpp"

#include "uwar/io/files.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <charconv>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <unordered_set>

#include "uwar/marker.hpp"
#include "uwar/error.hpp"

namespace uwar::io {

const StorageNode *StorageNode::find(const std::string &key) const {
  if (kind != Kind::Map) return nullptr;
  for (const auto &f : fields)
    if (f.first == key) return &f.second;
  return nullptr;
}

bool StorageNode::number(double *out) const {
  if (kind != Kind::Scalar || quoted || text.empty()) return false;
  // std::from_chars: the C locale's syntax whatever the process's locale (strtod would stop
  // at '.' in a host application that set a comma-decimal locale).
  const char *b = text.data(), *e = text.data() + text.size();
  if (*b == '+') ++b;
  double v = 0;
  const auto r = std::from_chars(b, e, v);
  if (r.ec != std::errc() || r.ptr != e || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

std::string shown(const std::string &text) {
  constexpr size_t kMax = 40;
  return text.size() <= kMax ? text : text.substr(0, kMax) + "...";
}

bool StorageNode::integer(long long *out, long long min, long long max) const {
  double v;
  if (!number(&v) || v != std::floor(v) || v < (double) min || v > (double) max) return false;
  *out = (long long) v;
  return true;
}

namespace {

class Failer {
 public:
  Failer(const std::string &path, const std::string &what) : path_(path), what_(what) {}
  [[noreturn]] void operator()(int line, const std::string &why) const {
    throw Error(what_ + " '" + path_ + "': line " + std::to_string(line) + ": " + why);
  }

 private:
  const std::string &path_, &what_;
};

bool blank(char c) { return c == ' ' || c == '\t'; }

// Values read so far, against kMaxStorageValues (both readers).
class ValueBudget {
 public:
  explicit ValueBudget(const Failer &fail) : fail_(fail) {}
  void take(int line) {
    if (++used_ > kMaxStorageValues)
      fail_(line, "holds more than " + std::to_string(kMaxStorageValues) + " values: not a settings file");
  }

 private:
  const Failer &fail_;
  size_t used_ = 0;
};

// Well-formed UTF-8 (no overlong forms, no surrogates, at most U+10FFFF).
bool valid_utf8(const char *s, size_t n) {
  for (size_t i = 0; i < n;) {
    const unsigned char c = s[i];
    if (c < 0x80) { ++i; continue; }
    int extra;
    unsigned cp;
    if (c >= 0xC2 && c <= 0xDF) extra = 1, cp = c & 0x1F;
    else if (c >= 0xE0 && c <= 0xEF) extra = 2, cp = c & 0x0F;
    else if (c >= 0xF0 && c <= 0xF4) extra = 3, cp = c & 0x07;
    else return false;
    if (i + extra >= n) return false;
    for (int k = 1; k <= extra; ++k) {
      const unsigned char d = s[i + k];
      if ((d >> 6) != 0x2) return false;
      cp = (cp << 6) | (d & 0x3F);
    }
    if ((extra == 2 && (cp < 0x800 || (cp >= 0xD800 && cp <= 0xDFFF))) || (extra == 3 && (cp < 0x10000 || cp > 0x10FFFF)))
      return false;
    i += extra + 1;
  }
  return true;
}

void append_utf8(std::string &out, unsigned cp) {
  if (cp < 0x80) {
    out += (char) cp;
  } else if (cp < 0x800) {
    out += (char) (0xC0 | (cp >> 6));
    out += (char) (0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    out += (char) (0xE0 | (cp >> 12));
    out += (char) (0x80 | ((cp >> 6) & 0x3F));
    out += (char) (0x80 | (cp & 0x3F));
  } else {
    out += (char) (0xF0 | (cp >> 18));
    out += (char) (0x80 | ((cp >> 12) & 0x3F));
    out += (char) (0x80 | ((cp >> 6) & 0x3F));
    out += (char) (0x80 | (cp & 0x3F));
  }
}

std::string rtrim(const std::string &s) {
  size_t e = s.size();
  while (e && (blank(s[e - 1]) || s[e - 1] == '\r')) --e;
  return s.substr(0, e);
}

const char *const kNotUtf8 = "is not valid UTF-8: not a YAML/XML/JSON text file";

void check_utf8(const std::string &text, const Failer &fail) {
  int no = 1;
  for (size_t pos = 0; pos <= text.size(); ++no) {
    size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    if (!valid_utf8(text.data() + pos, nl - pos)) fail(no, kNotUtf8);
    pos = nl + 1;
  }
}

// ------------------------------------------------------------------------------ YAML/JSON

struct Line {
  int no;          // 1-based line in the file
  size_t indent;   // column of the content
  bool tab_indent; // a tab before the content
  std::string text;  // the whole line, comment removed, right-trimmed
};

// Removes a "#" comment: one that starts a token, outside quotes.
std::string strip_comment(const std::string &line) {
  char quote = 0;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quote) {
      if (c == '\\' && quote == '"') ++i;
      else if (c == '\'' && quote == '\'' && i + 1 < line.size() && line[i + 1] == '\'') ++i;  // '' is a quote
      else if (c == quote) quote = 0;
      continue;
    }
    const char before = i ? line[i - 1] : ' ';
    const bool token_start = blank(before) || before == '[' || before == '{' || before == ',' || before == ':';
    if ((c == '"' || c == '\'') && token_start) quote = c;
    else if (c == '#' && blank(before)) return line.substr(0, i);
  }
  return line;
}

class YamlReader {
 public:
  YamlReader(std::vector<Line> lines, const Failer &fail) : lines_(std::move(lines)), fail_(fail), values_(fail) {}

  StorageNode document(int last_line) {
    if (lines_.empty()) fail_(last_line, "holds no settings (the file is empty)");
    StorageNode root = block(lines_[0].indent, 0);
    if (li_ < lines_.size())
      fail_(lines_[li_].no, "unexpected content after the document's top level (check the indentation)");
    return root;
  }

 private:
  std::vector<Line> lines_;
  const Failer &fail_;
  size_t li_ = 0;           // block parsing: the current line
  size_t fl_ = 0, fc_ = 0;  // flow parsing: line and column
  ValueBudget values_;

  // Every node starts here: its depth and the count of values are bounded.
  void enter(int depth, int line) {
    if (depth > kMaxStorageDepth) fail_(line, "nested deeper than " + std::to_string(kMaxStorageDepth) + " levels");
    values_.take(line);
  }

  static bool is_entry(const Line &l) {
    const std::string &t = l.text;
    return t[l.indent] == '-' && (l.indent + 1 == t.size() || blank(t[l.indent + 1]));
  }

  static size_t skip_blanks(const std::string &t, size_t c) {
    while (c < t.size() && blank(t[c])) ++c;
    return c;
  }

  // A quoted scalar starting at text[pos]; *end is just past its closing quote.
  StorageNode quoted(const std::string &text, size_t pos, size_t *end, int line) const {
    StorageNode n;
    n.kind = StorageNode::Kind::Scalar;
    n.quoted = true;
    n.line = line;
    const char q = text[pos];
    auto hex = [&](size_t at, int digits) {
      unsigned v = 0;
      for (int k = 0; k < digits; ++k) {
        const char h = at + k < text.size() ? text[at + k] : 0;
        const int d = h >= '0' && h <= '9' ? h - '0' : h >= 'a' && h <= 'f' ? h - 'a' + 10 : h >= 'A' && h <= 'F' ? h - 'A' + 10 : -1;
        if (d < 0) fail_(line, "a \\x, \\u or \\U escape needs " + std::to_string(digits) + " hex digits");
        v = v * 16 + d;
      }
      return v;
    };
    auto valid = [&](unsigned v) {
      if (v == 0 || v > 0x10FFFF || (v >= 0xD800 && v <= 0xDFFF)) fail_(line, "an escape names no valid character");
      return v;
    };
    for (size_t i = pos + 1; i < text.size();) {
      const char c = text[i];
      if (c == q) {
        if (q == '\'' && i + 1 < text.size() && text[i + 1] == '\'') {  // '' is a quote
          n.text += '\'';
          i += 2;
          continue;
        }
        *end = i + 1;
        return n;
      }
      if (c != '\\' || q == '\'') {
        n.text += c;
        ++i;
        continue;
      }
      if (i + 1 >= text.size()) break;
      const char e = text[i + 1];
      i += 2;
      switch (e) {
        case 'n': n.text += '\n'; break;
        case 't': n.text += '\t'; break;
        case 'r': n.text += '\r'; break;
        case 'b': n.text += '\b'; break;
        case 'f': n.text += '\f'; break;
        case '"': case '\\': case '/': case ' ': case '\'': n.text += e; break;
        case 'x': append_utf8(n.text, valid(hex(i, 2))); i += 2; break;
        case 'u': {
          unsigned v = hex(i, 4);
          i += 4;
          // JSON writes characters beyond U+FFFF as a surrogate pair: \uD83D\uDE00.
          if (v >= 0xD800 && v <= 0xDBFF && i + 6 <= text.size() && text[i] == '\\' && text[i + 1] == 'u') {
            const unsigned low = hex(i + 2, 4);
            if (low >= 0xDC00 && low <= 0xDFFF) {
              v = 0x10000 + ((v - 0xD800) << 10) + (low - 0xDC00);
              i += 6;
            }
          }
          append_utf8(n.text, valid(v));
          break;
        }
        case 'U': append_utf8(n.text, valid(hex(i, 8))); i += 8; break;
        default: fail_(line, std::string("unknown escape '\\") + e + "' in a quoted value");
      }
    }
    fail_(line, "a quoted value is not closed on its line (values span one line)");
  }

  // "key: ..." at the line's content: the key and the column after the colon.
  bool split_key(const Line &l, std::string *key, size_t *value_col) const {
    const std::string &t = l.text;
    size_t c = l.indent;
    if (t[c] == '[' || t[c] == '{') return false;
    if (t[c] == '"' || t[c] == '\'') {
      size_t end;
      const StorageNode k = quoted(t, c, &end, l.no);
      end = skip_blanks(t, end);
      if (end >= t.size() || t[end] != ':' || (end + 1 < t.size() && !blank(t[end + 1]))) return false;
      *key = k.text;
      *value_col = end + 1;
      return true;
    }
    for (size_t i = c; i < t.size(); ++i)
      if (t[i] == ':' && (i + 1 == t.size() || blank(t[i + 1]))) {
        *key = rtrim(t.substr(c, i - c));
        *value_col = i + 1;
        if (key->empty()) fail_(l.no, "a key is empty");
        return true;
      }
    return false;
  }

  StorageNode block(size_t indent, int depth) {
    Line &l = lines_[li_];
    enter(depth, l.no);
    if (l.tab_indent) fail_(l.no, "a tab in the indentation (YAML indents with spaces)");
    if (l.text[indent] == '!') {  // a tagged node, e.g. "- !!opencv-matrix" (OpenCV's vector<Mat>)
      size_t c = indent;
      while (c < l.text.size() && !blank(l.text[c])) ++c;
      std::string tag = l.text.substr(indent, c - indent);
      tag.erase(0, tag.find_first_not_of('!'));
      c = skip_blanks(l.text, c);
      StorageNode v;
      if (c < l.text.size()) {
        l.indent = c;  // the node follows the tag on its line
        v = block(c, depth + 1);
      } else {
        const int line = l.no;
        ++li_;
        if (li_ < lines_.size() && lines_[li_].indent > indent) v = block(lines_[li_].indent, depth + 1);
        else v.line = line;
      }
      v.type = tag;
      return v;
    }
    if (is_entry(l)) return sequence(indent, depth);
    std::string key;
    size_t col;
    if (split_key(l, &key, &col)) return map(indent, depth);
    return inline_value(l.indent, depth);
  }

  StorageNode map(size_t indent, int depth) {
    StorageNode m;
    m.kind = StorageNode::Kind::Map;
    m.line = lines_[li_].no;
    std::unordered_set<std::string> keys;
    while (li_ < lines_.size()) {
      const Line &l = lines_[li_];
      if (l.indent < indent) break;
      if (l.tab_indent) fail_(l.no, "a tab in the indentation (YAML indents with spaces)");
      if (l.indent > indent) fail_(l.no, "unexpected indentation (the line above ends its value)");
      if (is_entry(l)) fail_(l.no, "a '- ' list entry among the keys of a map");
      std::string key;
      size_t col;
      if (!split_key(l, &key, &col)) fail_(l.no, "expected 'key: value'");
      if (!keys.insert(key).second) fail_(l.no, "the key '" + key + "' appears twice");
      StorageNode v = value_after_key(col, indent, depth + 1);
      m.fields.emplace_back(std::move(key), std::move(v));
    }
    return m;
  }

  StorageNode value_after_key(size_t col, size_t indent, int depth) {
    const Line &l = lines_[li_];
    const int line = l.no;
    std::string tag;
    size_t c = skip_blanks(l.text, col);
    if (c < l.text.size() && l.text[c] == '!') {
      const size_t b = c;
      while (c < l.text.size() && !blank(l.text[c])) ++c;
      tag = l.text.substr(b, c - b);
      tag.erase(0, tag.find_first_not_of('!'));
      c = skip_blanks(l.text, c);
    }
    StorageNode v;
    if (c < l.text.size()) {
      v = inline_value(c, depth);
    } else {  // the value is on the next lines, or there is none
      ++li_;
      if (li_ < lines_.size() && lines_[li_].indent > indent) v = block(lines_[li_].indent, depth);
      else if (li_ < lines_.size() && lines_[li_].indent == indent && is_entry(lines_[li_])) v = sequence(indent, depth);
      else v.line = line;
    }
    if (!tag.empty()) v.type = tag;
    return v;
  }

  StorageNode sequence(size_t indent, int depth) {
    StorageNode s;
    s.kind = StorageNode::Kind::Sequence;
    s.line = lines_[li_].no;
    while (li_ < lines_.size()) {
      Line &l = lines_[li_];
      if (l.indent < indent) break;
      if (l.tab_indent) fail_(l.no, "a tab in the indentation (YAML indents with spaces)");
      if (l.indent > indent) fail_(l.no, "unexpected indentation (the line above ends its value)");
      if (!is_entry(l)) break;
      const size_t c = skip_blanks(l.text, l.indent + 1);
      if (c >= l.text.size()) {
        ++li_;
        if (li_ < lines_.size() && lines_[li_].indent > indent) s.items.push_back(block(lines_[li_].indent, depth + 1));
        else s.items.emplace_back().line = l.no;
      } else {
        l.indent = c;  // the entry's content is a node starting at column c
        s.items.push_back(block(c, depth + 1));
      }
    }
    return s;
  }

  // A value from column col of the current line: a scalar to the line's end, or a flow
  // collection, which may continue over the next lines. Leaves li_ on the line after it.
  StorageNode inline_value(size_t col, int depth) {
    const Line &l = lines_[li_];
    enter(depth, l.no);
    const char c = l.text[col];
    StorageNode v;
    if (c == '[' || c == '{') {
      fl_ = li_;
      fc_ = col;
      v = flow(depth);
      const Line &last = lines_[fl_];
      if (skip_blanks(last.text, fc_) < last.text.size())
        fail_(last.no, "unexpected text after the closing '" + std::string(1, last.text[fc_ - 1]) + "'");
      li_ = fl_ + 1;
      return v;
    }
    if (c == '"' || c == '\'') {
      size_t end;
      v = quoted(l.text, col, &end, l.no);
      if (skip_blanks(l.text, end) < l.text.size()) fail_(l.no, "unexpected text after the closing quote");
      ++li_;
      return v;
    }
    if (std::strchr("]},", c)) fail_(l.no, std::string("expected a value, found '") + c + "'");
    refuse_unsupported(c, l.no);
    v.kind = StorageNode::Kind::Scalar;
    v.line = l.no;
    v.text = rtrim(l.text.substr(col));
    if (v.text.find(": ") != std::string::npos || v.text.back() == ':')
      fail_(l.no, "': ' inside a plain value '" + shown(v.text) + "' (quote the value, or is a line break missing?)");
    ++li_;
    return v;
  }

  void refuse_unsupported(char c, int line) const {
    if (c == '|' || c == '>') fail_(line, "block scalars ('|', '>') are not supported: write the value on one line");
    if (c == '&' || c == '*') fail_(line, "anchors and aliases ('&', '*') are not supported");
    if (c == '?') fail_(line, "complex keys ('? ') are not supported");
    if (c == '@' || c == '`' || c == '%') fail_(line, std::string("a plain value cannot start with '") + c + "'");
  }

  // Flow style: skips blanks and line ends; false at the end of the file.
  bool flow_skip() {
    while (fl_ < lines_.size()) {
      const std::string &t = lines_[fl_].text;
      fc_ = skip_blanks(t, fc_);
      if (fc_ < t.size()) return true;
      ++fl_;
      fc_ = 0;
    }
    return false;
  }
  char flow_char() const { return lines_[fl_].text[fc_]; }
  int flow_line() const { return lines_[std::min(fl_, lines_.size() - 1)].no; }

  StorageNode flow(int depth) {
    if (!flow_skip()) fail_(lines_.back().no, "the file ends where a value was expected");
    const int line = flow_line();
    enter(depth, line);
    const char c = flow_char();
    StorageNode n;
    n.line = line;
    if (c == '[' || c == '{') {
      const char close = c == '[' ? ']' : '}';
      const std::string opened = std::string("the '") + c + "' opened on line " + std::to_string(line);
      n.kind = c == '[' ? StorageNode::Kind::Sequence : StorageNode::Kind::Map;
      std::unordered_set<std::string> keys;
      ++fc_;
      for (;;) {
        if (!flow_skip()) fail_(lines_.back().no, opened + " is not closed");
        if (flow_char() == close) {
          ++fc_;
          return n;
        }
        if (close == ']') {
          n.items.push_back(flow(depth + 1));
        } else {
          std::string key = flow_key();
          if (!keys.insert(key).second) fail_(flow_line(), "the key '" + key + "' appears twice");
          if (!flow_skip()) fail_(lines_.back().no, opened + " is not closed");
          StorageNode v;
          v.line = flow_line();
          if (flow_char() != ',' && flow_char() != '}') v = flow(depth + 1);
          n.fields.emplace_back(std::move(key), std::move(v));
        }
        if (!flow_skip()) fail_(lines_.back().no, opened + " is not closed");
        if (flow_char() == ',') ++fc_;
        else if (flow_char() != close)
          fail_(flow_line(), std::string("expected ',' or '") + close + "' in " + opened + ", found '" + flow_char() + "'");
      }
    }
    const std::string &t = lines_[fl_].text;
    if (c == '"' || c == '\'') {
      size_t end;
      n = quoted(t, fc_, &end, line);
      fc_ = end;
      return n;
    }
    if (c == '!') {
      const size_t b = fc_;
      while (fc_ < t.size() && !blank(t[fc_]) && !std::strchr(",[]{}", t[fc_])) ++fc_;
      std::string tag = t.substr(b, fc_ - b);
      tag.erase(0, tag.find_first_not_of('!'));
      n = flow(depth + 1);
      n.type = tag;
      return n;
    }
    if (std::strchr("]},:", c)) fail_(line, std::string("expected a value, found '") + c + "'");
    refuse_unsupported(c, line);
    const size_t b = fc_;
    while (fc_ < t.size() && !std::strchr(",[]{}", t[fc_]) &&
           !(t[fc_] == ':' && (fc_ + 1 == t.size() || blank(t[fc_ + 1]) || std::strchr(",[]{}", t[fc_ + 1]))))
      ++fc_;
    n.kind = StorageNode::Kind::Scalar;
    n.text = rtrim(t.substr(b, fc_ - b));
    return n;
  }

  // A flow map's "key:" (the colon on the key's line).
  std::string flow_key() {
    const int line = flow_line();
    const std::string &t = lines_[fl_].text;
    std::string key;
    if (flow_char() == '"' || flow_char() == '\'') {
      size_t end;
      key = quoted(t, fc_, &end, line).text;
      fc_ = end;
    } else {
      if (std::strchr("[]{},:", flow_char())) fail_(line, std::string("expected a key, found '") + flow_char() + "'");
      const size_t b = fc_;
      while (fc_ < t.size() && !std::strchr(",[]{}", t[fc_]) &&
             !(t[fc_] == ':' && (fc_ + 1 == t.size() || blank(t[fc_ + 1]) || std::strchr(",[]{}", t[fc_ + 1]))))
        ++fc_;
      key = rtrim(t.substr(b, fc_ - b));
    }
    fc_ = skip_blanks(t, fc_);
    if (fc_ >= t.size() || t[fc_] != ':') fail_(line, "expected ':' after the key '" + key + "'");
    ++fc_;
    return key;
  }
};

// Lines of a YAML/JSON text without directives, document markers and comments.
std::vector<Line> yaml_lines(const std::string &text, const Failer &fail, int *last_line) {
  std::vector<Line> lines;
  bool started = false, document_marker = false, ended = false;
  size_t pos = 0;
  int no = 0;
  while (pos < text.size()) {
    size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    ++no;
    if (!valid_utf8(text.data() + pos, nl - pos)) fail(no, kNotUtf8);
    std::string raw = text.substr(pos, nl - pos);
    pos = nl + 1;
    std::string t = rtrim(strip_comment(raw));
    size_t indent = 0;
    while (indent < t.size() && t[indent] == ' ') ++indent;
    if (indent == t.size()) continue;  // blank or comment
    const bool tab = t[indent] == '\t';
    if (tab) {
      while (indent < t.size() && blank(t[indent])) ++indent;
      if (indent == t.size()) continue;
    }
    if (ended) fail(no, "content after the document's end ('...')");
    if (indent == 0 && t[0] == '%' && !started) {
      if (t.compare(0, 5, "%YAML") != 0) fail(no, "only the %YAML directive is understood");
      continue;
    }
    if (indent == 0 && t.compare(0, 3, "---") == 0) {
      if (t.size() > 3 && !blank(t[3])) fail(no, "'---' must be followed by a blank or the line's end");
      if (started || document_marker) fail(no, "a second YAML document ('---'): a file holds one");
      document_marker = true;
      const size_t rest = t.find_first_not_of(" \t", 3);
      if (rest == std::string::npos) continue;
      started = true;
      lines.push_back({no, rest, false, t});
      continue;
    }
    if (indent == 0 && t.compare(0, 3, "...") == 0 && (t.size() == 3 || blank(t[3]))) {
      ended = true;
      continue;
    }
    started = true;
    lines.push_back({no, indent, tab, std::move(t)});
    if (lines.size() > kMaxStorageValues)
      fail(no, "holds more than " + std::to_string(kMaxStorageValues) + " lines: not a settings file");
  }
  *last_line = std::max(no, 1);
  return lines;
}

// ------------------------------------------------------------------------------ XML

class XmlReader {
 public:
  XmlReader(const std::string &s, size_t start, const Failer &fail) : s_(s), i_(start), fail_(fail), values_(fail) {
    for (size_t p = 0; p < s.size(); ++p)
      if (s[p] == '\n') newlines_.push_back(p);
  }

  StorageNode document() {
    skip_misc(true);
    if (i_ >= s_.size() || s_[i_] != '<') fail_(line_at(i_), "expected the root element <opencv_storage>");
    std::string name;
    const int line = line_at(i_);
    StorageNode root = element(0, &name);
    if (name != "opencv_storage") fail_(line, "the root element is <" + name + ">, expected <opencv_storage>");
    skip_misc(false);
    if (i_ < s_.size()) fail_(line_at(i_), "content after </opencv_storage>");
    if (root.kind == StorageNode::Kind::Empty) root.kind = StorageNode::Kind::Map;
    return root;
  }

 private:
  const std::string &s_;
  size_t i_;
  const Failer &fail_;
  std::vector<size_t> newlines_;
  ValueBudget values_;

  int line_at(size_t pos) const {
    return 1 + (int) (std::lower_bound(newlines_.begin(), newlines_.end(), pos) - newlines_.begin());
  }
  bool at(const char *lit) const { return s_.compare(i_, std::strlen(lit), lit) == 0; }
  void skip_space() {
    while (i_ < s_.size() && (blank(s_[i_]) || s_[i_] == '\n' || s_[i_] == '\r')) ++i_;
  }
  void skip_comment() {
    const int line = line_at(i_);
    const size_t end = s_.find("-->", i_ + 4);
    if (end == std::string::npos) fail_(line, "the comment '<!--' is not closed");
    i_ = end + 3;
  }
  // Blanks and comments (and, at the start, the <?xml ...?> declaration).
  void skip_misc(bool declaration) {
    for (;;) {
      skip_space();
      if (declaration && at("<?xml")) {
        const size_t end = s_.find("?>", i_);
        if (end == std::string::npos) fail_(line_at(i_), "the declaration '<?xml' is not closed");
        i_ = end + 2;
      } else if (at("<!--")) {
        skip_comment();
      } else if (at("<!") || at("<?")) {
        fail_(line_at(i_), "DTDs, CDATA and processing instructions are not supported");
      } else {
        return;
      }
      declaration = false;
    }
  }
  std::string name() {
    const size_t b = i_;
    while (i_ < s_.size() && (std::isalnum((unsigned char) s_[i_]) || std::strchr("_-.:", s_[i_]))) ++i_;
    return s_.substr(b, i_ - b);
  }
  // Text up to the next '<' (or `stop`), as written.
  std::string raw_until(char stop) {
    const size_t b = i_;
    while (i_ < s_.size() && s_[i_] != '<' && s_[i_] != stop) ++i_;
    return s_.substr(b, i_ - b);
  }
  // raw with its entities resolved.
  std::string decode(const std::string &raw, int line) const {
    std::string out;
    for (size_t i = 0; i < raw.size();) {
      if (raw[i] != '&') {
        out += raw[i++];
        continue;
      }
      const size_t semi = raw.find(';', i);
      const std::string e = semi == std::string::npos || semi - i > 12 ? "" : raw.substr(i + 1, semi - i - 1);
      if (e == "lt") out += '<';
      else if (e == "gt") out += '>';
      else if (e == "amp") out += '&';
      else if (e == "quot") out += '"';
      else if (e == "apos") out += '\'';
      else if (e.size() >= 2 && e[0] == '#') {
        const bool hex = e[1] == 'x';
        char *end = nullptr;
        const long cp = std::strtol(e.c_str() + (hex ? 2 : 1), &end, hex ? 16 : 10);
        if (*end || end == e.c_str() + (hex ? 2 : 1) || cp <= 0 || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))
          fail_(line, "'&" + e + ";' names no valid character");
        append_utf8(out, (unsigned) cp);
      } else {
        fail_(line, "an unknown entity or a bare '&' (write '&amp;')");
      }
      i = semi + 1;
    }
    return out;
  }

  StorageNode element(int depth, std::string *name_out) {
    const int line = line_at(i_);
    if (depth > kMaxStorageDepth) fail_(line, "nested deeper than " + std::to_string(kMaxStorageDepth) + " levels");
    values_.take(line);
    ++i_;  // '<'
    const std::string tag = name();
    if (tag.empty()) fail_(line, "expected an element name after '<'");
    *name_out = tag;
    StorageNode n;
    n.line = line;
    for (;;) {  // attributes
      skip_space();
      if (at("/>")) {
        i_ += 2;
        return n;
      }
      if (at(">")) {
        ++i_;
        break;
      }
      const std::string attr = name();
      if (attr.empty()) fail_(line_at(i_), "expected an attribute or '>' in <" + tag + ">");
      skip_space();
      if (!at("=")) fail_(line_at(i_), "expected '=' after the attribute '" + attr + "'");
      ++i_;
      skip_space();
      if (!at("\"") && !at("'")) fail_(line_at(i_), "the attribute '" + attr + "' needs a quoted value");
      const char q = s_[i_++];
      const std::string value = decode(raw_until(q), line_at(i_));
      if (i_ >= s_.size() || s_[i_] != q) fail_(line, "the value of the attribute '" + attr + "' is not closed");
      ++i_;
      if (attr == "type_id") n.type = value;
    }
    std::string text;
    std::vector<std::pair<std::string, StorageNode>> children;
    for (;;) {
      if (i_ >= s_.size()) fail_(line, "<" + tag + "> is not closed");
      if (at("</")) {
        i_ += 2;
        const std::string closing = name();
        skip_space();
        if (closing != tag || !at(">"))
          fail_(line_at(i_), "</" + closing + "> closes <" + tag + "> (opened on line " + std::to_string(line) + ")");
        ++i_;
        break;
      }
      if (at("<!--")) {
        skip_comment();
      } else if (at("<!") || at("<?")) {
        fail_(line_at(i_), "DTDs, CDATA and processing instructions are not supported");
      } else if (at("<")) {
        std::string child_name;
        StorageNode child = element(depth + 1, &child_name);
        children.emplace_back(std::move(child_name), std::move(child));
      } else {
        text += raw_until(0);  // entities are resolved per token: a quoted &quot; stays in its token
      }
    }
    if (!children.empty()) {
      if (text.find_first_not_of(" \t\r\n") != std::string::npos) fail_(line, "<" + tag + "> mixes text and elements");
      const bool items = children.front().first == "_";
      n.kind = items ? StorageNode::Kind::Sequence : StorageNode::Kind::Map;
      std::unordered_set<std::string> keys;
      for (auto &c : children) {
        if ((c.first == "_") != items)
          fail_(c.second.line, "<" + tag + "> mixes <_> entries and named elements");
        if (items) {
          n.items.push_back(std::move(c.second));
        } else {
          if (!keys.insert(c.first).second) fail_(c.second.line, "<" + c.first + "> appears twice in <" + tag + ">");
          n.fields.push_back(std::move(c));
        }
      }
      return n;
    }
    // Text: whitespace-separated tokens, "quoted" ones may hold blanks.
    std::vector<StorageNode> tokens;
    for (size_t p = 0; p < text.size();) {
      if (std::isspace((unsigned char) text[p])) { ++p; continue; }
      values_.take(line);
      StorageNode t;
      t.kind = StorageNode::Kind::Scalar;
      t.line = line;
      if (text[p] == '"') {
        const size_t e = text.find('"', p + 1);
        if (e == std::string::npos) fail_(line, "a quoted value in <" + tag + "> is not closed");
        t.text = decode(text.substr(p + 1, e - p - 1), line);
        t.quoted = true;
        p = e + 1;
      } else {
        const size_t b = p;
        while (p < text.size() && !std::isspace((unsigned char) text[p])) ++p;
        t.text = decode(text.substr(b, p - b), line);
      }
      tokens.push_back(std::move(t));
    }
    if (tokens.size() == 1) {
      std::string type = std::move(n.type);
      n = std::move(tokens[0]);
      n.type = std::move(type);
    } else if (tokens.size() > 1) {
      n.kind = StorageNode::Kind::Sequence;
      n.items = std::move(tokens);
    }
    return n;
  }
};

// JSON's "type_id" key is the type, as XML's attribute and YAML's tag are.
void lift_type_ids(StorageNode &n) {
  if (const StorageNode *t = n.find("type_id"); t && t->is_scalar() && n.type.empty()) n.type = t->text;
  for (auto &c : n.items) lift_type_ids(c);
  for (auto &f : n.fields) lift_type_ids(f.second);
}

}  // namespace

StorageNode parse_storage_text(const std::string &text, const std::string &path, const std::string &what) {
  const Failer fail(path, what);
  if (text.size() > kMaxStorageFileBytes)
    fail(1, "is larger than " + std::to_string(kMaxStorageFileBytes >> 20) + " MB: not a settings file");
  // Binary input first: no YAML/XML/JSON text holds a NUL byte.
  if (const size_t nul = text.find('\0'); nul != std::string::npos)
    fail(1 + (int) std::count(text.begin(), text.begin() + nul, '\n'), "holds a NUL byte: not a YAML/XML/JSON text file");
  size_t start = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;  // a byte order mark
  const size_t first = text.find_first_not_of(" \t\r\n", start);
  StorageNode root;
  if (first != std::string::npos && text[first] == '<') {
    check_utf8(text, fail);
    root = XmlReader(text, start, fail).document();
  } else {
    int last_line = 1;
    std::vector<Line> lines = yaml_lines(text.substr(start), fail, &last_line);
    root = YamlReader(std::move(lines), fail).document(last_line);
  }
  lift_type_ids(root);
  return root;
}

StorageNode read_storage_file(const std::string &path, const std::string &what) {
  if (path.size() >= 3 && path.compare(path.size() - 3, 3, ".gz") == 0)
    throw Error(what + " '" + path + "': gzipped files are not read (gunzip it first)");
  // Only a regular file, and bounded by the bytes actually read (uwar/io/files.hpp).
  const std::string text = read_regular_file(path, what, kMaxStorageFileBytes);
  return parse_storage_text(text, path, what);
}

}  // namespace uwar::io
