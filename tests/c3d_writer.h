// Test helper: writes a minimal C3D file (Intel, float storage) with points, analog channels and
// a ROTATION group, following the C3D User Guide, so that tests can build files with known
// content (recordings longer than 65535 frames, an IMU recorded as analog channels, rigid bodies).
#pragma once

#include <cstdint>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "imualign/quaternion.h"

namespace imualign::test {

struct C3dContent {
  double point_rate_hz = 100.0;
  std::size_t frames = 0;
  std::vector<std::string> point_labels;
  std::vector<Vector3d> points_mm;  ///< [frame * points + point]; NaN = invalid (residual -1).
  int analog_per_frame = 0;         ///< Samples per channel per frame.
  std::vector<std::string> analog_labels, analog_units;
  std::vector<std::vector<float>> analog;  ///< [channel][frame * analog_per_frame + k].
  std::vector<std::string> rotation_labels;
  std::vector<Quaterniond> rotations;      ///< [frame * bodies + body] (q_world_body); missing = untracked.
  std::vector<Vector3d> rotation_origin_mm;  ///< Same indexing; may be empty (zeros).
};

inline std::string c3d_bytes(const C3dContent& c) {
  auto i16 = [](int v) {
    const auto u = static_cast<std::uint16_t>(v);
    return std::string{static_cast<char>(u & 0xFF), static_cast<char>(u >> 8)};
  };
  auto f32 = [](double v) {
    const auto f = static_cast<float>(v);
    std::string s(4, '\0');
    std::memcpy(&s[0], &f, 4);
    return s;
  };
  auto text = [](const std::vector<std::string>& labels, std::size_t width) {
    std::string s;
    for (const auto& l : labels) s += (l + std::string(width, ' ')).substr(0, width);
    return s;
  };
  std::string params;
  auto record = [&](int id, const std::string& name, int type, const std::vector<int>& dims, const std::string& data) {
    std::string body;
    if (id > 0) {
      body += static_cast<char>(type);
      body += static_cast<char>(dims.size());
      for (int d : dims) body += static_cast<char>(d);
      body += data;
    }
    body += '\0';  // no description
    params += static_cast<char>(name.size());
    params += static_cast<char>(id);
    params += name;
    params += i16(static_cast<int>(2 + body.size()));
    params += body;
  };
  auto labels = [&](int group, const char* name, const std::vector<std::string>& l) {
    std::size_t width = 1;
    for (const auto& s : l) width = std::max(width, s.size());
    record(group, name, -1, {static_cast<int>(width), static_cast<int>(l.size())}, text(l, width));
  };
  const std::size_t points = c.point_labels.size(), channels = c.analog_labels.size(), bodies = c.rotation_labels.size();
  const std::size_t values_per_frame = 4 * points + channels * static_cast<std::size_t>(c.analog_per_frame);
  const std::size_t data_blocks = (c.frames * values_per_frame * 4 + 511) / 512;
  // Parameter blocks: estimated generously, fixed before the data start is written.
  const std::size_t param_blocks = 8;
  const std::size_t data_start = 2 + param_blocks;  // 1-based block
  const std::size_t rotation_start = data_start + data_blocks;
  const auto frames_lo = static_cast<int>(c.frames & 0xFFFF), frames_hi = static_cast<int>(c.frames >> 16);
  record(-1, "POINT", 0, {}, "");
  record(1, "USED", 2, {}, i16(static_cast<int>(points)));
  record(1, "SCALE", 4, {}, f32(-1.0));
  record(1, "RATE", 4, {}, f32(c.point_rate_hz));
  record(1, "FRAMES", 2, {}, i16(c.frames > 65535 ? 65535 : static_cast<int>(c.frames)));
  record(1, "DATA_START", 2, {}, i16(static_cast<int>(data_start)));
  record(1, "UNITS", -1, {2}, "mm");
  if (points > 0) labels(1, "LABELS", c.point_labels);
  record(-2, "ANALOG", 0, {}, "");
  record(2, "USED", 2, {}, i16(static_cast<int>(channels)));
  record(2, "RATE", 4, {}, f32(c.point_rate_hz * c.analog_per_frame));
  record(2, "GEN_SCALE", 4, {}, f32(1.0));
  if (channels > 0) {
    labels(2, "LABELS", c.analog_labels);
    labels(2, "UNITS", c.analog_units);
    std::string scale, offset;
    for (std::size_t k = 0; k < channels; ++k) scale += f32(1.0), offset += i16(0);
    record(2, "SCALE", 4, {static_cast<int>(channels)}, scale);
    record(2, "OFFSET", 2, {static_cast<int>(channels)}, offset);
  }
  record(-3, "TRIAL", 0, {}, "");
  record(3, "ACTUAL_START_FIELD", 2, {2}, i16(1) + i16(0));
  record(3, "ACTUAL_END_FIELD", 2, {2}, i16(frames_lo) + i16(frames_hi));
  if (bodies > 0) {
    record(-4, "ROTATION", 0, {}, "");
    record(4, "USED", 2, {}, i16(static_cast<int>(bodies)));
    record(4, "DATA_START", 2, {}, i16(static_cast<int>(rotation_start)));
    record(4, "RATIO", 2, {}, i16(1));
    labels(4, "LABELS", c.rotation_labels);
  }
  params += std::string(2, '\0');  // a record of name length 0 ends the list
  std::string file(512, '\0');
  auto put = [&](std::size_t o, const std::string& b) { file.replace(o, b.size(), b); };
  file[0] = 2;
  file[1] = 0x50;
  put(2, i16(static_cast<int>(points)));
  put(4, i16(static_cast<int>(channels) * c.analog_per_frame));
  put(6, i16(1));
  put(8, i16(c.frames > 65535 ? 65535 : static_cast<int>(c.frames)));
  put(12, f32(-1.0));
  put(16, i16(static_cast<int>(data_start)));
  put(18, i16(c.analog_per_frame));
  put(20, f32(c.point_rate_hz));
  if (params.size() + 4 > param_blocks * 512) throw std::length_error("c3d_bytes: too many parameters for 8 blocks");
  std::string section = std::string{0, 0, static_cast<char>(param_blocks), 84} + params;
  section.resize(param_blocks * 512, '\0');
  file += section;
  std::string data;
  data.reserve(data_blocks * 512);
  for (std::size_t i = 0; i < c.frames; ++i) {
    for (std::size_t j = 0; j < points; ++j) {
      const Vector3d& p = c.points_mm[i * points + j];
      const bool ok = p.allFinite();
      data += f32(ok ? p.x() : 0) + f32(ok ? p.y() : 0) + f32(ok ? p.z() : 0) + f32(ok ? 0.0 : -1.0);
    }
    for (int k = 0; k < c.analog_per_frame; ++k) {
      for (std::size_t ch = 0; ch < channels; ++ch) data += f32(c.analog[ch][i * static_cast<std::size_t>(c.analog_per_frame) + static_cast<std::size_t>(k)]);
    }
  }
  data.resize(data_blocks * 512, '\0');
  file += data;
  for (std::size_t i = 0; i < c.frames && bodies > 0; ++i) {
    for (std::size_t j = 0; j < bodies; ++j) {
      const Quaterniond& q = c.rotations[i * bodies + j];
      const bool ok = !is_missing(q);
      const Matrix3d r = ok ? q.toRotationMatrix() : Matrix3d::Zero();
      const Vector3d t = c.rotation_origin_mm.empty() ? Vector3d::Zero() : c.rotation_origin_mm[i * bodies + j];
      for (int col = 0; col < 4; ++col) {
        for (int row = 0; row < 4; ++row) {
          const double v = !ok ? std::nan("") : col < 3 ? (row < 3 ? r(row, col) : 0.0) : (row < 3 ? t[row] : 1.0);
          file += f32(v);
        }
      }
      file += f32(ok ? 0.0 : -1.0);
    }
  }
  return file;
}

}  // namespace imualign::test
