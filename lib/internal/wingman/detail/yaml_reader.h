#pragma once
// The strict YAML reader behind every wingman config (scenarios, campaigns): each mapping is
// read through a Map that marks the keys it knows; Finish() rejects the rest. Internal: used
// by wingman's own parsers, not a stable API.

#include <yaml-cpp/depthguard.h>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "wingman/config.h"

namespace wingman::detail {

inline int LineOf(const YAML::Node& n) {
  const YAML::Mark m = n.Mark();
  return m.line >= 0 ? m.line + 1 : 0;
}

// Bounds on what a loader accepts. No meaningful config comes near them; they exist so that
// a hostile or mistaken input (a YAML alias bomb, /dev/zero, a generated megabyte list) is
// refused at once with its place instead of hanging or exhausting memory.
inline constexpr std::size_t kMaxConfigBytes = 1 << 20;  ///< 1 MiB per file
inline constexpr long kMaxConfigNodes = 100'000;         ///< nodes, with aliases expanded
inline constexpr std::size_t kMaxNameBytes = 200;        ///< names and labels

/// The text of a config file: a regular file of at most kMaxConfigBytes. `who`, `line` and
/// `key` name the place that refers to it (the file itself: who = path, line 0, key "").
inline std::string ReadConfigText(const std::string& path, const std::string& who, int line,
                                  const std::string& key) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(st)) {
    throw ConfigError(who, line, key, "cannot open '" + path + "' for reading (no such file)");
  }
  if (!std::filesystem::is_regular_file(st)) {
    throw ConfigError(who, line, key, "expected a regular file, got '" + path + "'");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(who, line, key, "cannot open '" + path + "' for reading");
  // In chunks, to the bound and no further: a buffer of the bound's size would cost every
  // load a zeroed mebibyte (256 page faults, most of `wingman validate`'s start-up).
  std::string text;
  char chunk[8192];
  for (;;) {
    in.read(chunk, sizeof chunk);
    const auto got = static_cast<std::size_t>(in.gcount());
    if (got == 0) break;
    text.append(chunk, got);
    if (text.size() > kMaxConfigBytes) {
      throw ConfigError(who, line, key,
                        "expected a config file of at most " + std::to_string(kMaxConfigBytes) +
                            " bytes, '" + path + "' is larger");
    }
  }
  return text;
}

/// Visits the tree as the loaders see it (every alias expanded) and refuses it beyond
/// kMaxConfigNodes: an alias bomb is a few lines that stand for billions of nodes. The error
/// names the top-level key whose value crosses the limit.
inline void CheckExpandedSize(const YAML::Node& root, const std::string& file) {
  long budget = kMaxConfigNodes;
  auto walk = [&](const YAML::Node& top, const YAML::Node& at, const std::string& key) {
    std::vector<YAML::Node> todo{top};
    while (!todo.empty()) {
      const YAML::Node n = todo.back();
      todo.pop_back();
      if (--budget < 0) {
        throw ConfigError(file, LineOf(at), key,
                          "expected at most " + std::to_string(kMaxConfigNodes) +
                              " YAML nodes with aliases expanded, got more (an alias bomb?)");
      }
      if (n.IsMap()) {
        for (const auto& kv : n) {
          todo.push_back(kv.first);
          todo.push_back(kv.second);
        }
      } else if (n.IsSequence()) {
        for (const auto& x : n) todo.push_back(x);
      }
    }
  };
  if (!root.IsMap()) return walk(root, root, "");
  for (const auto& kv : root) {
    walk(kv.first, kv.first, "");
    walk(kv.second, kv.first, kv.first.IsScalar() ? kv.first.Scalar() : "");
  }
}

/// Counts a text's parse events (one per node or alias) and stops the parse beyond
/// kMaxConfigNodes: yaml-cpp 0.7 loops for ever, creating nodes, on some malformed inputs
/// (found by the fuzzer, docs/RELIABILITY.md), and a text of at most 1 MiB has fewer events.
class EventBudget : public YAML::EventHandler {
 public:
  struct Exceeded {
    YAML::Mark mark;
  };
  void OnDocumentStart(const YAML::Mark& m) override { Count(m); }
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark& m, YAML::anchor_t) override { Count(m); }
  void OnAlias(const YAML::Mark& m, YAML::anchor_t) override { Count(m); }
  void OnScalar(const YAML::Mark& m, const std::string&, YAML::anchor_t,
                const std::string&) override {
    Count(m);
  }
  void OnSequenceStart(const YAML::Mark& m, const std::string&, YAML::anchor_t,
                       YAML::EmitterStyle::value) override {
    Count(m);
  }
  void OnSequenceEnd() override {}
  void OnMapStart(const YAML::Mark& m, const std::string&, YAML::anchor_t,
                  YAML::EmitterStyle::value) override {
    Count(m);
  }
  void OnMapEnd() override {}

 private:
  void Count(const YAML::Mark& m) {
    if (++events_ > 2 * kMaxConfigNodes) throw Exceeded{m};
  }
  long events_{0};
};

/// Parses YAML text: one document, at most kMaxConfigNodes nodes with aliases expanded. A
/// syntax error becomes a ConfigError at its line in `file`.
inline YAML::Node LoadYaml(const std::string& text, const std::string& file) {
  if (text.size() > kMaxConfigBytes) {
    throw ConfigError(file, 0, "",
                      "expected a config of at most " + std::to_string(kMaxConfigBytes) +
                          " bytes, got " + std::to_string(text.size()));
  }
  // YAML admits no control character but tab, line feed and carriage return, inside quoted
  // strings too (c-printable; they are written as escapes there): yaml-cpp takes a NUL byte
  // as the end of a value and reads on.
  int line = 1;
  std::size_t column = 1;
  for (const char ch : text) {
    const auto u = static_cast<unsigned char>(ch);
    if (u == '\n') {
      ++line;
      column = 1;
      continue;
    }
    if ((u < 0x20 && u != '\t' && u != '\r') || u == 0x7f) {
      static const char* hex = "0123456789ABCDEF";
      throw ConfigError(file, line, "",
                        std::string("expected text, got the control character 0x") + hex[u >> 4] +
                            hex[u & 15] + " at column " + std::to_string(column) +
                            " (YAML allows only tab, line feed and carriage return; inside a "
                            "double-quoted string write it as an escape such as \\x00)");
    }
    ++column;
  }
  std::vector<YAML::Node> docs;
  try {
    {  // first the events alone, bounded; then the nodes
      std::istringstream in(text);
      YAML::Parser parser(in);
      EventBudget budget;
      while (parser.HandleNextDocument(budget)) {
      }
    }
    docs = YAML::LoadAll(text);
  } catch (const EventBudget::Exceeded& ex) {
    throw ConfigError(file, ex.mark.line >= 0 ? ex.mark.line + 1 : 0, "",
                      "not valid YAML: more than " + std::to_string(2 * kMaxConfigNodes) +
                          " nodes in " + std::to_string(text.size()) +
                          " bytes (yaml-cpp does not end on a ',' outside [ ] or { })");
  } catch (const YAML::DeepRecursion& ex) {  // yaml-cpp's own message says "bad file"
    throw ConfigError(
        file, ex.mark.line >= 0 ? ex.mark.line + 1 : 0, "",
        "not valid YAML: nested deeper than " + std::to_string(ex.depth() - 1) + " levels");
  } catch (const YAML::Exception& ex) {
    throw ConfigError(file, ex.mark.line >= 0 ? ex.mark.line + 1 : 0, "",
                      "not valid YAML: " + ex.msg);
  }
  if (docs.size() > 1) {
    throw ConfigError(file, LineOf(docs[1]), "",
                      "expected one YAML document, got " + std::to_string(docs.size()) +
                          " (a second one after '---' would be ignored)");
  }
  if (docs.empty()) return YAML::Node();
  CheckExpandedSize(docs[0], file);
  return docs[0];
}

/// What a config's top-level keys say it is, by keys that only one kind has together:
/// "a tuning job" (campaign, parameters), "a campaign" (scenario with runs, seed or
/// dispersions), "a scenario" (duration_s with leader, followers or schedule); "" otherwise.
inline std::string KindOf(const YAML::Node& root) {
  if (!root.IsMap()) return "";
  const YAML::Node& r = root;  // const: looking a key up adds nothing
  auto has = [&](const char* k) { return static_cast<bool>(r[k]); };
  if (has("campaign") && has("parameters")) return "a tuning job";
  if (has("scenario") && (has("runs") || has("seed") || has("dispersions"))) return "a campaign";
  if (has("duration_s") && (has("leader") || has("followers") || has("schedule"))) {
    return "a scenario";
  }
  return "";
}

/// KindOf a config's text; "" when it is not YAML a loader would take.
inline std::string KindOfText(const std::string& text) {
  try {
    return KindOf(LoadYaml(text, ""));
  } catch (const ConfigError&) {
    return "";
  }
}

/// What each kind of file is for, for the message that names a file of the wrong kind.
inline std::string KindHint(const std::string& kind) {
  if (kind == "a scenario") return "a scenario is flown by wingman sim and named by a campaign";
  if (kind == "a campaign") return "a campaign is flown by wingman mc and named by a tuning job";
  return "a tuning job is run by wingman tune";
}

/// Refuses, at its first line, a config of another kind than `expected` ("a campaign"): a
/// scenario where a campaign belongs is named as such, not reported as a missing key.
inline void RefuseOtherKind(const YAML::Node& root, const std::string& file,
                            const std::string& expected) {
  const std::string kind = KindOf(root);
  if (kind.empty() || kind == expected) return;
  throw ConfigError(
      file, LineOf(root), "",
      "expected " + expected + " file, got " + kind + " file (" + KindHint(kind) + ")");
}

inline std::string Describe(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return "nothing";
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list of " + std::to_string(n.size());
  return "a mapping";
}

inline std::string Num(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

/// v's text as yaml-cpp writes it (%.17g, which reads back as v), by std::to_chars: yaml-cpp's
/// own conversion goes through a string stream.
inline std::string NumberText(double v) {
  if (!std::isfinite(v)) return YAML::Node(v).Scalar();  // yaml-cpp's .inf, .nan
  char text[40];
  const std::to_chars_result r =
      std::to_chars(text, text + sizeof text, v, std::chars_format::general, 17);
  return {text, r.ptr};
}

inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// A numeric range; open ends exclude the bound.
struct Range {
  double lo{-kInf}, hi{kInf};
  bool lo_open{false}, hi_open{false};
  bool Contains(double v) const {
    return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  }
  std::string Text() const {
    if (lo == 0 && lo_open && hi == kInf) return "a positive number";
    if (lo == 0 && !lo_open && hi == kInf) return "a non-negative number";
    if (lo == -kInf && hi == kInf) return "a finite number";
    return std::string("a number in ") + (lo_open ? "(" : "[") + Num(lo) + ", " + Num(hi) +
           (hi_open ? ")" : "]");
  }
};
inline const Range kAny{};
inline const Range kPositive{0, kInf, true, false};
inline const Range kNonNegative{0, kInf, false, false};
/// NED positions: 10,000 km either way is past any flight the flat-earth model means, and
/// keeps every distance and its square finite.
inline const Range kPositionM{-1e7, 1e7};

/// Strict reader of one YAML mapping: every key read is marked, Finish() rejects the rest.
class Map {
 public:
  Map(const std::string& file, const YAML::Node& node, std::string path)
      : file_(file), node_(node), path_(std::move(path)) {
    if (!node_.IsMap()) Fail(node_, path_, "expected a mapping, got " + Describe(node_));
    for (const auto& kv : node_) entries_.emplace_back(kv.first.Scalar(), kv.second);
  }

  [[noreturn]] void Fail(const YAML::Node& at, const std::string& key,
                         const std::string& msg) const {
    throw ConfigError(file_, LineOf(at), key, msg);
  }
  const std::string& file() const { return file_; }
  const YAML::Node& node() const { return node_; }
  std::string Key(const std::string& k) const {
    return path_.empty() ? k : k.empty() ? path_ : path_ + "." + k;
  }

  bool Has(const std::string& k) const { return static_cast<bool>(Find(k)); }

  /// Key k's node (the first, as yaml-cpp's lookup), or an undefined node: false, as a
  /// missing key's. Looked up in the keys' index (yaml-cpp's own lookup of a missing key
  /// builds a string stream for its message).
  YAML::Node Raw(const std::string& k) {
    used_.insert(k);
    return Find(k);
  }

  double ToNumber(const YAML::Node& v, const std::string& key, const Range& r) const {
    double x = 0;
    if (!NumberOf(v, r, &x)) Fail(v, key, "expected " + r.Text() + ", got " + Describe(v));
    return x;
  }

  std::optional<double> OptNumber(const std::string& k, const Range& r) {
    const YAML::Node v = Raw(k);
    if (!v) return std::nullopt;
    double x = 0;
    if (!NumberOf(v, r, &x)) Fail(v, Key(k), "expected " + r.Text() + ", got " + Describe(v));
    return x;
  }
  double Number(const std::string& k, double def, const Range& r) {
    return OptNumber(k, r).value_or(def);
  }
  double Required(const std::string& k, const Range& r) {
    if (!Has(k)) Fail(node_, Key(k), "missing; expected " + r.Text());
    return *OptNumber(k, r);
  }
  /// Angle given in degrees in the file, returned in radians.
  double Angle(const std::string& k, double def_rad, const Range& deg_range) {
    const auto v = OptNumber(k, deg_range);
    return v ? Deg(*v) : def_rad;
  }
  int Int(const std::string& k, int def, int lo, int hi) {
    const YAML::Node v = Raw(k);
    if (!v) return def;
    const std::string want =
        "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    long long x = 0;
    try {
      if (!v.IsScalar()) throw YAML::Exception(YAML::Mark(), "");
      if (!PlainInteger(v.Scalar(), &x)) x = v.as<long long>();
    } catch (const YAML::Exception&) {
      Fail(v, Key(k), "expected " + want + ", got " + Describe(v));
    }
    if (x < lo || x > hi) Fail(v, Key(k), "expected " + want + ", got " + Describe(v));
    return static_cast<int>(x);
  }
  std::optional<std::string> OptString(const std::string& k) {
    const YAML::Node v = Raw(k);
    if (!v) return std::nullopt;
    if (!v.IsScalar()) Fail(v, Key(k), "expected a string, got " + Describe(v));
    return v.Scalar();
  }
  /// A name or label: 1 to kMaxNameBytes bytes, no control characters (they would corrupt
  /// the text output, CSV headers and stores that carry it).
  std::optional<std::string> OptName(const std::string& k) {
    const auto v = OptString(k);
    if (!v) return v;
    if (v->empty() || v->size() > kMaxNameBytes) {
      Fail(node_[k], Key(k),
           "expected a name of 1 to " + std::to_string(kMaxNameBytes) + " bytes, got " +
               std::to_string(v->size()));
    }
    for (const unsigned char c : *v) {
      if (c < 0x20 || c == 0x7f) {
        Fail(node_[k], Key(k),
             "expected a name without control characters, got byte " + std::to_string(c));
      }
    }
    return v;
  }
  std::string Choice(const std::string& k, const std::string& def,
                     const std::vector<std::string>& allowed) {
    const YAML::Node v = Raw(k);
    if (!v) return def;
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    if (!v.IsScalar() || std::find(allowed.begin(), allowed.end(), v.Scalar()) == allowed.end()) {
      Fail(v, Key(k), "expected one of " + list + ", got " + Describe(v));
    }
    return v.Scalar();
  }
  std::vector<double> Vector(const YAML::Node& v, const std::string& key, std::size_t n,
                             const Range& r) const {
    if (!v.IsSequence() || v.size() != n) {
      Fail(v, key, "expected a list of " + std::to_string(n) + " numbers, got " + Describe(v));
    }
    std::vector<double> out;
    for (std::size_t i = 0; i < n; ++i) {
      out.push_back(ToNumber(v[i], key + "[" + std::to_string(i) + "]", r));
    }
    return out;
  }
  std::optional<std::vector<double>> OptVector(const std::string& k, std::size_t n,
                                               const Range& r) {
    const YAML::Node v = Raw(k);
    if (!v) return std::nullopt;
    return Vector(v, Key(k), n, r);
  }
  Eigen::MatrixXd Matrix(const std::string& k, int rows, int cols) {
    const YAML::Node v = Raw(k);
    const std::string key = Key(k);
    const std::string want =
        "a " + std::to_string(rows) + "x" + std::to_string(cols) + " matrix (a list of rows)";
    if (!v) Fail(node_, key, "missing; expected " + want);
    if (!v.IsSequence() || static_cast<int>(v.size()) != rows) {
      Fail(v, key, "expected " + want + ", got " + Describe(v));
    }
    Eigen::MatrixXd m(rows, cols);
    for (int i = 0; i < rows; ++i) {
      const auto row = Vector(v[i], key + "[" + std::to_string(i) + "]", cols, kAny);
      for (int j = 0; j < cols; ++j) m(i, j) = row[j];
    }
    return m;
  }
  std::optional<Map> Sub(const std::string& k) {
    const YAML::Node v = Raw(k);
    if (!v) return std::nullopt;
    return Map(file_, v, Key(k));
  }

  void Finish() const {
    std::set<std::string> seen;
    for (const auto& kv : node_) {
      const std::string k = kv.first.Scalar();
      if (!seen.insert(k).second) Fail(kv.first, Key(k), "duplicate key");
      if (!used_.count(k)) {
        std::string known;
        for (const auto& u : used_) known += (known.empty() ? "" : ", ") + u;
        Fail(kv.first, Key(k), "unknown key (known here: " + known + ")");
      }
    }
  }

 private:
  YAML::Node Find(const std::string& k) const {
    for (const auto& [key, value] : entries_) {
      if (key == k) return value;
    }
    return YAML::Node(YAML::NodeType::Undefined);
  }
  /// A plain decimal integer (no sign but '-', no leading zero: yaml-cpp reads "017" as
  /// octal) by std::from_chars, into `*x`; false for any other text, which yaml-cpp reads.
  static bool PlainInteger(const std::string& t, long long* x) {
    const std::size_t d = !t.empty() && t[0] == '-' ? 1 : 0;
    if (t.size() == d || (t[d] == '0' && t.size() > d + 1)) return false;
    const auto r = std::from_chars(t.data(), t.data() + t.size(), *x);
    return r.ec == std::errc() && r.ptr == t.data() + t.size();
  }
  /// Whether `v` is a finite number in `r`, into `*x`. What yaml-cpp's as<double> reads, with
  /// a plain decimal ([-]digits[.digits][e[+-]digits]) read by std::from_chars: both round
  /// correctly, so to the same double.
  static bool NumberOf(const YAML::Node& v, const Range& r, double* x) {
    if (!v.IsScalar()) return false;
    const std::string& t = v.Scalar();
    // std::from_chars refuses what underflows to zero, which yaml-cpp reads as 0: that, like
    // any text but a plain decimal, goes to yaml-cpp.
    if (!PlainDecimal(t) || std::from_chars(t.data(), t.data() + t.size(), *x).ec != std::errc()) {
      try {
        *x = v.as<double>();
      } catch (const YAML::Exception&) {
        return false;
      }
    }
    return std::isfinite(*x) && r.Contains(*x);
  }
  static bool PlainDecimal(const std::string& t) {
    std::size_t i = 0;
    const std::size_t n = t.size();
    auto digits = [&] {
      const std::size_t from = i;
      while (i < n && t[i] >= '0' && t[i] <= '9') ++i;
      return i > from;
    };
    if (i < n && t[i] == '-') ++i;
    if (!digits()) return false;
    if (i < n && t[i] == '.') {
      ++i;
      if (!digits()) return false;
    }
    if (i < n && (t[i] == 'e' || t[i] == 'E')) {
      ++i;
      if (i < n && (t[i] == '+' || t[i] == '-')) ++i;
      if (!digits()) return false;
    }
    return i == n;
  }

  std::string file_;
  YAML::Node node_;
  std::string path_;
  std::vector<std::pair<std::string, YAML::Node>> entries_;  // the keys in order, and values
  std::set<std::string> used_;
};

}  // namespace wingman::detail
