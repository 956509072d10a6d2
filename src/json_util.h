// The JSON pieces every result file shares (calibrate's result, evaluate's summary, the joint
// result of calibrate-set): numbers that may not be finite, vectors, quaternions, matrices, and
// the provenance object.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "imualign/errors.h"
#include "report.h"

namespace imualign::json_util {

using nlohmann::json;

/// A number, or null where it is not finite (an unobservable axis's 1-sigma).
inline json number(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }
inline json vec(const Vector3d& v) { return json::array({number(v[0]), number(v[1]), number(v[2])}); }
/// Scalar first, w >= 0.
inline json quat(const Quaterniond& q) {
  const auto c = quat_to_wxyz(canonical(q));
  return json::array({c[0], c[1], c[2], c[3]});
}
inline json matrix(const Matrix3d& m) {
  json rows = json::array();
  for (int i = 0; i < 3; ++i) rows.push_back(vec(m.row(i).transpose()));
  return rows;
}

/// "provenance": tool, version, created_utc, command_line, inputs (role, path, size_bytes, crc32
/// as 8 hex digits) and, where recorded, read_options.
inline json provenance(const Provenance& p) {
  json j;
  j["tool"] = "imualign";
  j["version"] = version();
  j["created_utc"] = p.created_utc.empty() ? utc_now() : p.created_utc;
  j["command_line"] = p.command_line;
  json inputs = json::array();
  for (const InputFile& f : p.inputs) {
    char crc[16];
    std::snprintf(crc, sizeof crc, "%08x", f.crc32);
    inputs.push_back({{"role", f.role}, {"path", f.path}, {"size_bytes", f.size_bytes}, {"crc32", crc}});
  }
  j["inputs"] = inputs;
  if (!p.read_options.empty()) {
    json ro = json::object();
    for (const auto& [key, value] : p.read_options) ro[key] = value;
    j["read_options"] = ro;
  }
  if (!p.options.empty()) j["options"] = json::parse(p.options);
  return j;
}

/// One JSON value, nothing after it, and no key twice in one object (the last would silently win).
/// Throws InputError naming `path` and `what` the file should be.
inline json parse_strict(const std::string& text, const std::string& path, const std::string& what) {
  std::vector<std::vector<std::string>> keys;
  std::string duplicate;
  // Nothing we read nests deeper than a few levels; a file nested thousands deep would overflow
  // the stack of the recursive functions that later walk it (dump, destructors).
  constexpr int kMaxDepth = 64;
  const json::parser_callback_t check = [&](int depth, json::parse_event_t event, json& parsed) {
    if (depth > kMaxDepth) throw InputError(path, 0, 0, what + " nested deeper than " + std::to_string(kMaxDepth) + " levels");
    if (event == json::parse_event_t::object_start) keys.emplace_back();
    if (event == json::parse_event_t::object_end && !keys.empty()) keys.pop_back();
    if (event == json::parse_event_t::key && !keys.empty()) {
      const std::string k = parsed.get<std::string>();
      if (std::find(keys.back().begin(), keys.back().end(), k) != keys.back().end() && duplicate.empty()) duplicate = k;
      keys.back().push_back(k);
    }
    return true;
  };
  json j;
  try {
    j = json::parse(text, check);
  } catch (const json::exception& e) {
    throw InputError(path, 0, 0, "not valid JSON (" + what + "): " + e.what());
  }
  if (!duplicate.empty()) throw InputError(path, 0, 0, "the key '" + duplicate + "' appears twice in one object");
  return j;
}

}  // namespace imualign::json_util
