// A minimal reader of MATLAB 5 MAT-files, for the published BROAD results (results_madgwick.mat,
// written by SciPy's savemat with compression): numeric arrays, possibly inside structs, each
// returned as doubles under its dotted name ("total_rmse_deg.trial_07_..."). Cells, strings and
// other classes are skipped. Test code only; written from MathWorks' "MAT-File Format" (2021).
#pragma once

#include <zlib.h>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace mat5 {

using Variables = std::map<std::string, std::vector<double>>;

namespace detail {

constexpr std::uint32_t kInt8 = 1, kUint8 = 2, kInt16 = 3, kUint16 = 4, kInt32 = 5, kUint32 = 6, kSingle = 7,
                        kDouble = 9, kInt64 = 12, kUint64 = 13, kMatrix = 14, kCompressed = 15;
constexpr std::uint8_t kStructClass = 2;

struct Element {
  std::uint32_t type = 0;
  const unsigned char* data = nullptr;
  std::size_t size = 0;
};

// The element at *pos (little-endian), advancing *pos past it and its padding to 8 bytes.
inline Element next(const std::vector<unsigned char>& b, std::size_t* pos) {
  if (*pos + 8 > b.size()) throw std::runtime_error("MAT: element tag beyond the end");
  std::uint32_t type = 0, size = 0;
  std::memcpy(&type, &b[*pos], 4);
  std::memcpy(&size, &b[*pos + 4], 4);
  Element e;
  if ((type >> 16) != 0) {  // small data element: the data in the tag's second word
    e.type = type & 0xffff;
    e.size = type >> 16;
    e.data = &b[*pos + 4];
    *pos += 8;
    return e;
  }
  e.type = type;
  e.size = size;
  if (*pos + 8 + size > b.size()) throw std::runtime_error("MAT: element data beyond the end");
  e.data = &b[*pos + 8];
  *pos += 8 + size;
  if (type != kCompressed) *pos += (8 - size % 8) % 8;
  return e;
}

inline std::vector<double> numbers(const Element& e) {
  std::vector<double> v;
  auto take = [&](auto zero) {
    using T = decltype(zero);
    const std::size_t n = e.size / sizeof(T);
    for (std::size_t i = 0; i < n; ++i) {
      T x;
      std::memcpy(&x, e.data + i * sizeof(T), sizeof(T));
      v.push_back(static_cast<double>(x));
    }
  };
  switch (e.type) {
    case kDouble: take(double{}); break;
    case kSingle: take(float{}); break;
    case kInt8: take(std::int8_t{}); break;
    case kUint8: take(std::uint8_t{}); break;
    case kInt16: take(std::int16_t{}); break;
    case kUint16: take(std::uint16_t{}); break;
    case kInt32: take(std::int32_t{}); break;
    case kUint32: take(std::uint32_t{}); break;
    case kInt64: take(std::int64_t{}); break;
    case kUint64: take(std::uint64_t{}); break;
    default: throw std::runtime_error("MAT: unexpected numeric type " + std::to_string(e.type));
  }
  return v;
}

// One miMATRIX's contents (without its tag), named `name` (empty: take the array's own name).
inline void matrix(const std::vector<unsigned char>& b, std::size_t begin, std::size_t end, std::string name,
                   Variables* out) {
  if (begin == end) return;  // an empty array
  std::vector<unsigned char> body(b.begin() + static_cast<std::ptrdiff_t>(begin), b.begin() + static_cast<std::ptrdiff_t>(end));
  std::size_t pos = 0;
  const Element flags = next(body, &pos);
  const Element dims = next(body, &pos);
  const Element array_name = next(body, &pos);
  if (flags.size < 8) throw std::runtime_error("MAT: array flags too short");
  const std::uint8_t klass = flags.data[0];
  std::size_t count = 1;
  for (std::size_t i = 0; i + 4 <= dims.size; i += 4) {
    std::int32_t d;
    std::memcpy(&d, dims.data + i, 4);
    count *= static_cast<std::size_t>(d);
  }
  if (name.empty()) name.assign(reinterpret_cast<const char*>(array_name.data), array_name.size);
  if (klass == kStructClass) {
    const Element length = next(body, &pos);
    std::int32_t field_length = 0;
    std::memcpy(&field_length, length.data, 4);
    const Element names = next(body, &pos);
    std::vector<std::string> fields;
    for (std::size_t i = 0; field_length > 0 && i + static_cast<std::size_t>(field_length) <= names.size;
         i += static_cast<std::size_t>(field_length)) {
      fields.emplace_back(reinterpret_cast<const char*>(names.data + i));  // NUL-padded
    }
    for (std::size_t k = 0; k < count; ++k) {
      for (const std::string& f : fields) {
        const std::size_t at = pos;
        const Element field = next(body, &pos);
        if (field.type != kMatrix) throw std::runtime_error("MAT: a struct field that is not an array");
        matrix(body, at + 8, at + 8 + field.size, name + "." + f, out);
      }
    }
    return;
  }
  if (klass >= 6 && klass <= 15) {  // double, single, the integer classes
    (*out)[name] = numbers(next(body, &pos));
  }
  // cells, characters, sparse, objects: skipped
}

}  // namespace detail

/// Every numeric array of the file. Throws std::runtime_error on a file it cannot read.
inline Variables read(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::vector<unsigned char> b((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (b.size() < 128 || b[126] != 'I' || b[127] != 'M') throw std::runtime_error(path + ": not a little-endian MAT 5 file");
  Variables out;
  std::size_t pos = 128;
  while (pos < b.size()) {
    const std::size_t at = pos;
    const detail::Element e = detail::next(b, &pos);
    if (e.type == detail::kMatrix) {
      detail::matrix(b, at + 8, at + 8 + e.size, "", &out);
    } else if (e.type == detail::kCompressed) {
      std::vector<unsigned char> inflated(e.size * 4 + 1024);
      z_stream z{};
      if (inflateInit(&z) != Z_OK) throw std::runtime_error("zlib");
      z.next_in = const_cast<unsigned char*>(e.data);
      z.avail_in = static_cast<uInt>(e.size);
      int rc = Z_OK;
      while (rc != Z_STREAM_END) {
        if (z.total_out == inflated.size()) inflated.resize(inflated.size() * 2);
        z.next_out = inflated.data() + z.total_out;
        z.avail_out = static_cast<uInt>(inflated.size() - z.total_out);
        rc = inflate(&z, Z_NO_FLUSH);
        if (rc != Z_OK && rc != Z_STREAM_END) {
          inflateEnd(&z);
          throw std::runtime_error(path + ": a compressed element does not inflate");
        }
      }
      inflated.resize(z.total_out);
      inflateEnd(&z);
      std::size_t p = 0;
      while (p < inflated.size()) {
        const std::size_t a = p;
        const detail::Element inner = detail::next(inflated, &p);
        if (inner.type == detail::kMatrix) detail::matrix(inflated, a + 8, a + 8 + inner.size, "", &out);
      }
    }
  }
  return out;
}

}  // namespace mat5
