// C3D reader. Format: www.c3d.org "The C3D File Format User Guide" (header words, parameter
// records, processor types 84 Intel / 85 DEC / 86 SGI-MIPS).
#include "io/c3d.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "text_cells.h"
#include "time_axis.h"

#include <Eigen/Geometry>

#include "imualign/errors.h"
#include "io/file.h"

namespace imualign {
namespace {

enum class Processor { intel, dec, mips };

// Bounds-checked little/big-endian access to the file's bytes, by processor type.
class Bytes {
 public:
  Bytes(std::string path, std::string data) : path_(std::move(path)), data_(std::move(data)) {}
  std::size_t size() const { return data_.size(); }
  const std::string& path() const { return path_; }
  void need(std::size_t offset, std::size_t count, const char* what) const {
    if (offset > data_.size() || count > data_.size() - offset) {
      throw InputError(path_, 0, 0,
                       std::string("truncated: ") + what + " at byte " + std::to_string(offset) + " runs past the end (" +
                           std::to_string(data_.size()) + " bytes, block " + std::to_string(offset / 512 + 1) + ")");
    }
  }
  std::uint8_t u8(std::size_t o) const {
    need(o, 1, "a byte");
    return static_cast<std::uint8_t>(data_[o]);
  }
  std::int8_t i8(std::size_t o) const { return static_cast<std::int8_t>(u8(o)); }
  std::uint16_t u16(std::size_t o) const {
    need(o, 2, "a 16-bit word");
    const auto b0 = static_cast<std::uint8_t>(data_[o]), b1 = static_cast<std::uint8_t>(data_[o + 1]);
    return proc_ == Processor::mips ? static_cast<std::uint16_t>(b0 << 8 | b1) : static_cast<std::uint16_t>(b1 << 8 | b0);
  }
  std::int16_t i16(std::size_t o) const { return static_cast<std::int16_t>(u16(o)); }
  float f32(std::size_t o) const {
    need(o, 4, "a float");
    std::uint8_t b[4];
    std::memcpy(b, data_.data() + o, 4);
    std::uint8_t le[4] = {0, 0, 0, 0};
    switch (proc_) {
      case Processor::intel: std::memcpy(le, b, 4); break;
      case Processor::mips: le[0] = b[3], le[1] = b[2], le[2] = b[1], le[3] = b[0]; break;
      case Processor::dec:  // VAX F: 16-bit halves swapped, exponent bias 2 higher
        le[0] = b[2], le[1] = b[3], le[2] = b[0], le[3] = b[1];
        break;
    }
    std::uint32_t bits;
    std::memcpy(&bits, le, 4);
    float f;
    std::memcpy(&f, &bits, 4);
    if (proc_ == Processor::dec) {
      if ((bits & 0x7F800000u) == 0) return 0.0f;  // VAX zero (exponent 0)
      f /= 4.0f;
    }
    return f;
  }
  std::string str(std::size_t o, std::size_t n) const {
    need(o, n, "text");
    return data_.substr(o, n);
  }
  void set_processor(Processor p) { proc_ = p; }

 private:
  std::string path_;
  std::string data_;
  Processor proc_ = Processor::intel;
};

std::string trim(const std::string& s) { return std::string(io::trim_view(s)); }

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// The parameter records (User Guide, "Parameter section"). Lenient where real files are: a record
// may point past the declared section (BTK's parameterOverflow), a zero offset ends the list.
// Inside the declared section any printable name is taken (writers use '.', '#', ...); past it
// only a plain one, since there the chain may have run into other data.
bool valid_name(const std::string& name, bool strict) {
  if (name.empty()) return false;
  for (char c : name) {
    const auto u = static_cast<unsigned char>(c);
    if (strict ? !(std::isalnum(u) || c == '_') : (u < 0x20 || u == 0x7F)) return false;
  }
  return true;
}

void read_parameters(const Bytes& b, std::size_t start, C3dFile* file) {
  // The declared section; records beyond it are read only while they are well-formed.
  const std::size_t declared_end = start + 512 * std::max<std::size_t>(1, b.u8(start + 2));
  std::map<int, std::string> groups;
  struct Pending {
    int group;
    std::string name;
    C3dParameter p;
  };
  std::vector<Pending> pending;
  std::size_t pos = start + 4;
  for (int guard = 0; guard < 100000; ++guard) {
    if (pos + 2 > b.size()) break;
    const int nchar = b.i8(pos);
    if (nchar == 0) break;
    const int id = b.i8(pos + 1);
    const auto len = static_cast<std::size_t>(std::abs(nchar));
    if (pos + 2 + len > b.size()) break;
    const std::string name = upper(trim(b.str(pos + 2, len)));
    if (!valid_name(name, pos >= declared_end)) {
      if (pos >= declared_end) break;  // past the section: the chain ran into other data
      throw InputError(b.path(), 0, 0, "a parameter record at byte " + std::to_string(pos) + " (block " +
                                           std::to_string(pos / 512 + 1) + ") has no valid name: bad parameter section");
    }
    const std::size_t offset_at = pos + 2 + len;
    const std::uint16_t offset = b.u16(offset_at);
    const std::size_t body = offset_at + 2;
    if (id < 0) {
      groups[-id] = name;
    } else if (id > 0) {
      Pending pr{id, name, {}};
      pr.p.type = b.i8(body);
      const int ndims = b.u8(body + 1);
      std::size_t count = 1;
      for (int d = 0; d < ndims; ++d) {
        pr.p.dims.push_back(b.u8(body + 2 + static_cast<std::size_t>(d)));
        count *= static_cast<std::size_t>(pr.p.dims.back());
      }
      const std::size_t data = body + 2 + static_cast<std::size_t>(ndims);
      const int t = pr.p.type;
      if (t != -1 && t != 1 && t != 2 && t != 4) {
        if (pos >= declared_end) break;
        throw InputError(b.path(), 0, 0,
                         "parameter " + name + " at byte " + std::to_string(pos) + " has unknown type " + std::to_string(t));
      }
      const std::size_t elem = static_cast<std::size_t>(std::abs(t));
      b.need(data, elem * count, ("parameter " + name).c_str());
      if (t == -1) {
        const std::size_t l = ndims > 0 ? static_cast<std::size_t>(pr.p.dims[0]) : count;
        const std::size_t n = l > 0 ? count / l : 0;
        for (std::size_t k = 0; k < n; ++k) pr.p.strings.push_back(trim(b.str(data + k * l, l)));
        if (ndims <= 1) pr.p.strings = {trim(b.str(data, count))};
      } else {
        for (std::size_t k = 0; k < count; ++k) {
          const std::size_t o = data + k * elem;
          pr.p.numbers.push_back(t == 1 ? static_cast<double>(b.i8(o)) : t == 2 ? static_cast<double>(b.i16(o))
                                                                                 : static_cast<double>(b.f32(o)));
        }
      }
      pending.push_back(std::move(pr));
    }
    if (offset == 0) break;
    const std::size_t next = offset_at + offset;
    if (next <= pos) break;  // a record that points backwards would loop
    pos = next;
  }
  for (auto& pr : pending) {
    const auto g = groups.find(pr.group);
    const std::string group = g != groups.end() ? g->second : "GROUP" + std::to_string(pr.group);
    file->parameters[group + ":" + pr.name] = std::move(pr.p);
  }
}

const C3dParameter* find(const C3dFile& f, const std::string& key) {
  const auto it = f.parameters.find(key);
  return it == f.parameters.end() ? nullptr : &it->second;
}

double first_number(const C3dFile& f, const std::string& key, double fallback) {
  const C3dParameter* p = find(f, key);
  return p != nullptr && !p->numbers.empty() ? p->numbers.front() : fallback;
}

// An int16 parameter read as unsigned (frame counts above 32767).
double unsigned_number(const C3dParameter& p, std::size_t i) {
  const double v = p.numbers[i];
  return p.type == 2 && v < 0 ? v + 65536.0 : v;
}

// A frame number or block from a parameter, which may be a float of any value: outside
// +-2^40 (or NaN) it is taken as 0 rather than cast, which would be undefined.
long as_long(double v) { return std::abs(v) <= 1099511627776.0 ? static_cast<long>(v) : 0; }

// A count parameter (USED): an int16 read as unsigned; anything outside 0..65535 (a float
// parameter can hold any value) is taken as 0 rather than cast, which would be undefined.
int count_of(const C3dFile& f, const std::string& key, int fallback) {
  const C3dParameter* p = find(f, key);
  if (p == nullptr || p->numbers.empty()) return fallback;
  const double v = unsigned_number(*p, 0);
  return v >= 0.0 && v <= 65535.0 ? static_cast<int>(v) : 0;
}

// GROUP:LABELS, LABELS2, ... up to count entries, as stored (trimmed).
std::vector<std::string> labels_of(const C3dFile& f, const std::string& group, const char* name, std::size_t count) {
  std::vector<std::string> out;
  for (int k = 1; k < 100 && out.size() < count; ++k) {
    const C3dParameter* l = find(f, group + ":" + name + (k == 1 ? std::string() : std::to_string(k)));
    if (l == nullptr) break;
    for (const auto& s : l->strings) {
      if (out.size() < count) out.push_back(s);
    }
  }
  return out;
}

// Labels made unique and never empty: "T8", "T8_2"; an empty one becomes PREFIX<n>.
std::vector<std::string> unique_labels(const std::vector<std::string>& raw, std::size_t count, const std::string& prefix) {
  std::vector<std::string> out;
  std::map<std::string, int> seen;
  for (std::size_t j = 0; j < count; ++j) {
    std::string label = j < raw.size() ? raw[j] : "";
    if (label.empty()) label = prefix + std::to_string(j + 1);
    const int n = ++seen[label];
    out.push_back(n == 1 ? label : label + "_" + std::to_string(n));
  }
  return out;
}

// Events: the header's block (words 151-234: count, 18 times, flags, 4-character labels), then
// the EVENT group (or EVENTS, as BKIN writes it): TIMES are minutes and seconds pairs.
void read_events(const Bytes& b, C3dFile* f) {
  const int n = b.u16(300);
  if (n > 0 && n <= 18) {
    for (int k = 0; k < n; ++k) {
      C3dEvent e;
      e.time_s = b.f32(304 + 4 * static_cast<std::size_t>(k));
      e.label = trim(b.str(396 + 4 * static_cast<std::size_t>(k), 4));
      e.from_header = true;
      if (std::isfinite(e.time_s)) f->events.push_back(e);
    }
  }
  for (const char* group : {"EVENT", "EVENTS"}) {
    const C3dParameter* times = find(*f, std::string(group) + ":TIMES");
    if (times == nullptr || times->numbers.size() < 2) continue;
    std::size_t count = times->numbers.size() / 2;
    if (find(*f, std::string(group) + ":USED") != nullptr) {
      count = std::min(count, static_cast<std::size_t>(count_of(*f, std::string(group) + ":USED", 0)));
    }
    const auto labels = labels_of(*f, group, "LABELS", count);
    const auto contexts = labels_of(*f, group, "CONTEXTS", count);
    const auto descriptions = labels_of(*f, group, "DESCRIPTIONS", count);
    for (std::size_t k = 0; k < count; ++k) {
      C3dEvent e;
      e.time_s = 60.0 * times->numbers[2 * k] + times->numbers[2 * k + 1];
      e.label = k < labels.size() ? labels[k] : "";
      e.context = k < contexts.size() ? contexts[k] : "";
      e.description = k < descriptions.size() ? descriptions[k] : "";
      if (std::isfinite(e.time_s)) f->events.push_back(e);
    }
  }
}

// The ROTATION group: from block DATA_START, per frame RATIO subframes of USED bodies, each 17
// floats (a 4x4 transform column by column, then a reliability; floats whatever POINT:SCALE).
void read_rotations(const Bytes& b, C3dFile* f) {
  const auto bodies = static_cast<std::size_t>(count_of(*f, "ROTATION:USED", 0));
  if (bodies == 0) return;
  const double start_block = first_number(*f, "ROTATION:DATA_START", 0);
  if (!(start_block >= 1) || start_block > static_cast<double>(b.size() / 512 + 1)) {
    f->warnings.push_back("ROTATION:DATA_START is missing or beyond the end of the file: rigid bodies not read");
    return;
  }
  double ratio = first_number(*f, "ROTATION:RATIO", 0);
  if (!(ratio >= 1) && f->point_rate_hz > 0) ratio = std::round(first_number(*f, "ROTATION:RATE", 0) / f->point_rate_hz);
  if (!(ratio >= 1)) ratio = 1;
  if (ratio > 1000 || !(f->point_rate_hz > 0)) {
    f->warnings.push_back("ROTATION:RATIO or the point rate is implausible: rigid bodies not read");
    return;
  }
  ratio = std::floor(ratio);
  const auto subframes = static_cast<std::size_t>(ratio);
  f->rotation_rate_hz = f->point_rate_hz * ratio;
  const std::size_t start = (static_cast<std::size_t>(start_block) - 1) * 512;
  const std::size_t frame_bytes = subframes * bodies * 17 * 4;
  const std::size_t available = start < b.size() ? (b.size() - start) / frame_bytes : 0;
  const std::size_t frames = std::min(f->frames_declared, available);
  if (frames < f->frames_declared) {
    f->warnings.push_back("the ROTATION section holds " + std::to_string(frames) + " complete frames of the " +
                          std::to_string(f->frames_declared) + " declared (file truncated?)");
  }
  const std::vector<std::string> labels = unique_labels(labels_of(*f, "ROTATION", "LABELS", bodies), bodies, "ROTATION");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  f->rigid_bodies.resize(bodies);
  for (std::size_t j = 0; j < bodies; ++j) {
    C3dRigidBody& body = f->rigid_bodies[j];
    body.label = labels[j];
    body.orientation.time_s.reserve(frames * subframes);
    for (std::size_t i = 0; i < frames * subframes; ++i) {
      const std::size_t o = start + (i * bodies + j) * 17 * 4;
      Eigen::Matrix4d t;
      for (int k = 0; k < 16; ++k) t(k % 4, k / 4) = b.f32(o + 4 * static_cast<std::size_t>(k));
      const double reliability = b.f32(o + 64);
      body.orientation.time_s.push_back(static_cast<double>(i) / f->rotation_rate_hz);
      const Matrix3d r = t.topLeftCorner<3, 3>();
      if (!(reliability >= 0.0) || !t.allFinite()) {
        body.orientation.q_world_marker.push_back(missing_quat());
        body.position_world_m.emplace_back(nan, nan, nan);
        continue;
      }
      if ((r.transpose() * r - Matrix3d::Identity()).norm() > 0.01 || r.determinant() < 0.0) {
        ++body.not_rotations;
        body.orientation.q_world_marker.push_back(missing_quat());
        body.position_world_m.emplace_back(nan, nan, nan);
        continue;
      }
      body.orientation.q_world_marker.push_back(Quaterniond(r).normalized());
      body.position_world_m.push_back(t.block<3, 1>(0, 3) * f->unit_to_m);
    }
    if (body.not_rotations > 0) {
      f->warnings.push_back("rigid body " + body.label + ": " + std::to_string(body.not_rotations) +
                            " matrices are not rotations (taken as not tracked)");
    }
  }
}

}  // namespace

bool looks_like_c3d(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char h[2] = {0, 0};
  in.read(h, 2);
  return in.gcount() == 2 && static_cast<std::uint8_t>(h[1]) == 0x50 && h[0] != 0;
}

C3dFile read_c3d(const std::string& path, const C3dReadOptions& options) {
  return read_c3d_bytes(path, io::read_file(path), options);
}

C3dFile read_c3d_bytes(const std::string& path, std::string bytes, const C3dReadOptions& options) {
  Bytes b(path, std::move(bytes));
  if (b.size() == 0) throw InputError(path, 0, 0, "the file is empty (expected a C3D header block)");
  if (b.size() < 512) throw InputError(path, 0, 0, "shorter than one 512-byte header block: not a C3D file");
  if (b.u8(1) != 0x50) throw InputError(path, 0, 0, "byte 2 is not the C3D key 0x50: not a C3D file");
  const std::size_t param_block = b.u8(0);
  if (param_block < 2) throw InputError(path, 0, 0, "the header points to parameter block " + std::to_string(param_block));
  const std::size_t param_start = (param_block - 1) * 512;
  b.need(param_start, 4, "the parameter section header");
  C3dFile f;
  switch (b.u8(param_start + 3)) {
    case 84: f.processor = "Intel"; b.set_processor(Processor::intel); break;
    case 85: f.processor = "DEC"; b.set_processor(Processor::dec); break;
    case 86: f.processor = "MIPS"; b.set_processor(Processor::mips); break;
    default:
      throw InputError(path, 0, 0, "processor type " + std::to_string(b.u8(param_start + 3)) + " at byte " +
                                       std::to_string(param_start + 3) + " (block " + std::to_string(param_block) +
                                       ") is not 84 (Intel), 85 (DEC) or 86 (MIPS): bad parameter section");
  }
  read_parameters(b, param_start, &f);

  // Header words (1-based word w at byte 2 (w - 1)).
  const int header_points = b.u16(2);
  const int header_analog_per_frame = b.u16(4);
  const long header_first = b.u16(6);
  const long header_last = b.u16(8);
  const double header_scale = b.f32(12);
  const int header_data_start = b.u16(16);
  const int header_analog_samples = b.u16(18);
  const double header_rate = b.f32(20);

  f.points = count_of(f, "POINT:USED", header_points);
  f.point_scale = first_number(f, "POINT:SCALE", header_scale);
  f.float_storage = f.point_scale < 0.0;
  f.point_rate_hz = first_number(f, "POINT:RATE", header_rate);
  if (!io::plausible_rate(f.point_rate_hz)) f.point_rate_hz = header_rate;
  f.analog_samples_per_frame = header_analog_samples;
  f.analog_channels = count_of(f, "ANALOG:USED", 0);
  // Analog values per frame: ANALOG:USED x samples per frame where the parameter exists (some
  // writers, e.g. MotionMonitor, put an inconsistent count in the header), else the header's.
  const int analog_values = find(f, "ANALOG:USED") != nullptr ? f.analog_channels * header_analog_samples
                                                              : header_analog_per_frame;
  f.data_start_block = header_data_start > 0 ? header_data_start
                                             : static_cast<int>(std::clamp(as_long(first_number(f, "POINT:DATA_START", 0)), 0L, 65535L));
  if (f.data_start_block <= 0) throw InputError(path, 0, 0, "no data start block in the header or POINT:DATA_START");
  f.first_frame = header_first;
  f.last_frame = header_last;
  const C3dParameter* start = find(f, "TRIAL:ACTUAL_START_FIELD");
  const C3dParameter* end = find(f, "TRIAL:ACTUAL_END_FIELD");
  if (start != nullptr && end != nullptr && start->numbers.size() >= 2 && end->numbers.size() >= 2) {
    f.first_frame = as_long(unsigned_number(*start, 0) + 65536.0 * unsigned_number(*start, 1));
    f.last_frame = as_long(unsigned_number(*end, 0) + 65536.0 * unsigned_number(*end, 1));
  }
  long declared = f.last_frame - f.first_frame + 1;
  if (const C3dParameter* frames = find(f, "POINT:FRAMES"); frames != nullptr && !frames->numbers.empty()) {
    // The header's 16-bit last frame cannot count past 65535: POINT:FRAMES can.
    declared = std::max(declared, as_long(unsigned_number(*frames, 0)));
  }
  if (declared < 0) declared = 0;
  f.frames_declared = static_cast<std::size_t>(declared);

  // Labels: POINT:LABELS, LABELS2, ... for POINT:USED points; the same for ANALOG.
  const auto points = static_cast<std::size_t>(f.points);
  f.raw_labels = labels_of(f, "POINT", "LABELS", points);
  f.markers.labels = unique_labels(f.raw_labels, points, "POINT");
  const auto channels = static_cast<std::size_t>(std::max(0, f.analog_channels));
  f.analog_labels = unique_labels(labels_of(f, "ANALOG", "LABELS", channels), channels, "ANALOG");
  f.analog_units = labels_of(f, "ANALOG", "UNITS", channels);
  f.analog_units.resize(channels);
  f.analog_rate_hz = first_number(f, "ANALOG:RATE", f.point_rate_hz * header_analog_samples);
  if (const C3dParameter* u = find(f, "POINT:UNITS"); u != nullptr && !u->strings.empty()) f.units = u->strings.front();
  if (f.units.empty()) f.units = "mm";
  const std::string unit = upper(f.units);
  if (unit == "MM") f.unit_to_m = 1e-3;
  else if (unit == "CM") f.unit_to_m = 1e-2;
  else if (unit == "M") f.unit_to_m = 1.0;
  else if (unit == "DM") f.unit_to_m = 0.1;
  else {
    f.unit_to_m = 1e-3;
    f.warnings.push_back("unknown POINT:UNITS '" + f.units + "': taken as mm");
  }

  // Data: per frame, points x 4 values, then the analog values; 2 bytes each, or 4 with floats.
  const std::size_t word = f.float_storage ? 4 : 2;
  const std::size_t frame_bytes = (4 * static_cast<std::size_t>(f.points) + static_cast<std::size_t>(analog_values)) * word;
  const std::size_t data_start = static_cast<std::size_t>(f.data_start_block - 1) * 512;
  if (data_start > b.size()) {
    throw InputError(path, 0, 0, "the data start block " + std::to_string(f.data_start_block) + " lies beyond the end of the file");
  }
  // Without point or analog data (a ROTATION-only file) the frames hold nothing here; they are
  // bounded by the file's size all the same, so that no declared count can exhaust memory.
  std::size_t available = frame_bytes > 0 ? (b.size() - data_start) / frame_bytes : std::min(f.frames_declared, b.size());
  f.frames = std::min(f.frames_declared, available);
  if (f.frames < f.frames_declared) {
    f.warnings.push_back("the data section holds " + std::to_string(f.frames) + " complete frames of the " +
                         std::to_string(f.frames_declared) + " declared (file truncated?)");
  }
  if (f.points > 0 && !(std::abs(f.point_scale) > 0.0 && std::isfinite(f.point_scale))) {
    throw InputError(path, 0, 0, "POINT:SCALE is " + std::to_string(f.point_scale) +
                                     ": expected a nonzero number (negative = float storage)");
  }
  const double scale = std::abs(f.point_scale);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  f.markers.time_s.resize(f.frames);
  f.markers.positions_world_m.resize(f.frames * static_cast<std::size_t>(f.points));
  for (std::size_t i = 0; i < f.frames; ++i) {
    f.markers.time_s[i] = static_cast<double>(i) / f.point_rate_hz;
    const std::size_t frame = data_start + i * frame_bytes;
    for (int j = 0; j < f.points; ++j) {
      const std::size_t o = frame + static_cast<std::size_t>(j) * 4 * word;
      Vector3d p;
      double fourth;
      if (f.float_storage) {
        p = Vector3d(b.f32(o), b.f32(o + 4), b.f32(o + 8));
        fourth = b.f32(o + 12);
      } else {
        p = Vector3d(b.i16(o), b.i16(o + 2), b.i16(o + 4)) * scale;
        fourth = b.i16(o + 6);
      }
      Vector3d& out = f.markers.positions_world_m[i * static_cast<std::size_t>(f.points) + static_cast<std::size_t>(j)];
      if (fourth < 0.0 || !p.allFinite()) {
        out.setConstant(nan);
        ++f.invalid_samples;
      } else {
        out = p * f.unit_to_m;
      }
    }
  }
  if (!io::plausible_rate(f.point_rate_hz) && f.frames > 0) {
    throw InputError(path, 0, 0, "no plausible point rate (POINT:RATE or the header's: expected 0 < Hz <= 1e6)");
  }
  if (options.analog && channels > 0 && header_analog_samples > 0) {
    // Per frame, after the points: for each subframe, every channel (value = (raw - OFFSET) x
    // SCALE x GEN_SCALE; raw unsigned with ANALOG:FORMAT UNSIGNED).
    const C3dParameter* scale_p = find(f, "ANALOG:SCALE");
    const C3dParameter* offset_p = find(f, "ANALOG:OFFSET");
    const C3dParameter* format_p = find(f, "ANALOG:FORMAT");
    const bool unsigned_raw = format_p != nullptr && !format_p->strings.empty() && upper(format_p->strings[0]) == "UNSIGNED";
    const double gen_scale = first_number(f, "ANALOG:GEN_SCALE", 1.0);
    const auto per_frame = static_cast<std::size_t>(header_analog_samples);
    f.analog.assign(channels, std::vector<double>(f.frames * per_frame));
    for (std::size_t c = 0; c < channels; ++c) {
      const double sc = (scale_p != nullptr && c < scale_p->numbers.size() ? scale_p->numbers[c] : 1.0) * gen_scale;
      double off = offset_p != nullptr && c < offset_p->numbers.size() ? offset_p->numbers[c] : 0.0;
      if (unsigned_raw && offset_p != nullptr && c < offset_p->numbers.size()) off = unsigned_number(*offset_p, c);
      for (std::size_t i = 0; i < f.frames; ++i) {
        const std::size_t frame = data_start + i * frame_bytes + 4 * points * word;
        for (std::size_t k = 0; k < per_frame; ++k) {
          const std::size_t o = frame + (k * channels + c) * word;
          const double raw = f.float_storage ? static_cast<double>(b.f32(o))
                                             : unsigned_raw ? static_cast<double>(b.u16(o)) : static_cast<double>(b.i16(o));
          f.analog[c][i * per_frame + k] = (raw - off) * sc;
        }
      }
    }
  }
  read_events(b, &f);
  read_rotations(b, &f);
  return f;
}

}  // namespace imualign
