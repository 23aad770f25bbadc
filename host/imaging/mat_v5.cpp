#include "imaging/mat_v5.h"

#include <zlib.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <span>
#include <system_error>

namespace impasto::imaging {
namespace fs = std::filesystem;

namespace {

// Data types and array classes: "MAT-File Format" Tables 1-1 and 1-3.
enum MatType : uint32_t {
  kMiInt8 = 1, kMiUint8 = 2, kMiInt16 = 3, kMiUint16 = 4, kMiInt32 = 5, kMiUint32 = 6,
  kMiSingle = 7, kMiDouble = 9, kMiInt64 = 12, kMiUint64 = 13, kMiMatrix = 14,
  kMiCompressed = 15,
};
constexpr uint32_t kMxDoubleClass = 6;
constexpr uint32_t kMxUint64Class = 15;
constexpr uint32_t kComplexFlag = 0x08;        // bit 4 of the flags byte (Figure 1-7)
constexpr size_t kHeaderBytes = 128;
constexpr size_t kMaxInflatedBytes = size_t{1} << 30;  // refuse zip bombs beyond 1 GiB

using Bytes = std::span<const uint8_t>;

uint32_t Le32(Bytes b, size_t at) {
  return static_cast<uint32_t>(b[at]) | static_cast<uint32_t>(b[at + 1]) << 8 |
         static_cast<uint32_t>(b[at + 2]) << 16 | static_cast<uint32_t>(b[at + 3]) << 24;
}

struct Element {
  uint32_t type = 0;
  Bytes data;
  size_t next = 0;  // offset of the following element
};

// One data element at `pos`: the normal 8-byte tag or the "small data element" form
// (Figure 1-6: byte count in the upper 16 bits, data in the tag's second word).  Elements are
// padded to 8 bytes, except miCOMPRESSED ones, whose byte count is exact.
Result<Element> ReadElement(Bytes b, size_t pos, const std::string& where) {
  if (pos + 8 > b.size()) return MakeError(ErrorCode::kParse, "truncated data element tag", where);
  Element e;
  const uint32_t w0 = Le32(b, pos);
  if ((w0 >> 16) != 0) {
    const uint32_t n = w0 >> 16;
    if (n > 4) return MakeError(ErrorCode::kParse, "malformed small data element", where);
    e.type = w0 & 0xffffu;
    e.data = b.subspan(pos + 4, n);
    e.next = pos + 8;
    return e;
  }
  e.type = w0;
  const size_t n = Le32(b, pos + 4);
  if (n > b.size() - pos - 8) {
    return MakeError(ErrorCode::kParse, "data element runs past the end (truncated file?)", where);
  }
  e.data = b.subspan(pos + 8, n);
  const size_t padded = e.type == kMiCompressed ? n : (n + 7) / 8 * 8;
  e.next = std::min(b.size(), pos + 8 + padded);
  return e;
}

Result<std::vector<uint8_t>> Inflate(Bytes in, const std::string& where) {
  z_stream zs{};
  if (inflateInit(&zs) != Z_OK) return MakeError(ErrorCode::kInternal, "zlib init failed", where);
  std::vector<uint8_t> out(std::max<size_t>(in.size() * 4, 4096));
  zs.next_in = const_cast<Bytef*>(in.data());  // zlib's API is not const-correct
  zs.avail_in = static_cast<uInt>(in.size());
  int rc = Z_OK;
  while (rc == Z_OK) {
    if (zs.total_out == out.size()) {
      if (out.size() >= kMaxInflatedBytes) break;
      out.resize(std::min(out.size() * 2, kMaxInflatedBytes));
    }
    zs.next_out = out.data() + zs.total_out;
    zs.avail_out = static_cast<uInt>(out.size() - zs.total_out);
    rc = inflate(&zs, Z_NO_FLUSH);
  }
  const size_t produced = zs.total_out;
  inflateEnd(&zs);
  if (rc != Z_STREAM_END) {
    return MakeError(ErrorCode::kParse,
                     "compressed element does not inflate (zlib code " + std::to_string(rc) +
                         "; truncated or corrupt)",
                     where);
  }
  out.resize(produced);
  return out;
}

template <typename T>
void Convert(Bytes data, std::vector<double>& out) {
  const size_t n = data.size() / sizeof(T);
  out.resize(n);
  for (size_t i = 0; i < n; ++i) {
    T v;
    std::memcpy(&v, data.data() + i * sizeof(T), sizeof(T));  // alignment-safe
    out[i] = static_cast<double>(v);
  }
}

Status ConvertNumeric(const Element& e, std::vector<double>& out, const std::string& where) {
  switch (e.type) {
    case kMiInt8: Convert<int8_t>(e.data, out); break;
    case kMiUint8: Convert<uint8_t>(e.data, out); break;
    case kMiInt16: Convert<int16_t>(e.data, out); break;
    case kMiUint16: Convert<uint16_t>(e.data, out); break;
    case kMiInt32: Convert<int32_t>(e.data, out); break;
    case kMiUint32: Convert<uint32_t>(e.data, out); break;
    case kMiSingle: Convert<float>(e.data, out); break;
    case kMiDouble: Convert<double>(e.data, out); break;
    case kMiInt64: Convert<int64_t>(e.data, out); break;
    case kMiUint64: Convert<uint64_t>(e.data, out); break;
    default:
      return MakeError(ErrorCode::kParse, "array data of unknown type " + std::to_string(e.type),
                       where);
  }
  return OkStatus();
}

// Parses the contents of an miMATRIX element (Figure 1-7).  `numeric` is false for arrays
// this reader does not decode (cells, structs, chars, sparse, complex).
Result<MatArray> ParseMatrix(Bytes m, const std::string& where, bool& numeric) {
  MatArray a;
  IMPASTO_ASSIGN_OR_RETURN(const Element flags, ReadElement(m, 0, where));
  if (flags.type != kMiUint32 || flags.data.size() < 8) {
    return MakeError(ErrorCode::kParse, "array flags missing", where);
  }
  const uint32_t w0 = Le32(flags.data, 0);
  const uint32_t cls = w0 & 0xffu;
  const bool complex = ((w0 >> 8) & kComplexFlag) != 0;
  IMPASTO_ASSIGN_OR_RETURN(const Element dims, ReadElement(m, flags.next, where));
  if (dims.type != kMiInt32 || dims.data.size() < 8 || dims.data.size() % 4 != 0) {
    return MakeError(ErrorCode::kParse, "array dimensions missing", where);
  }
  size_t count = 1;
  for (size_t i = 0; i < dims.data.size(); i += 4) {
    const auto d = static_cast<int32_t>(Le32(dims.data, i));
    if (d < 0) return MakeError(ErrorCode::kParse, "negative array dimension", where);
    a.dims.push_back(d);
    // Dimensions whose product wraps around could match the stored values' count and pass
    // off an array whose dims do not describe its data.
    if (__builtin_mul_overflow(count, static_cast<size_t>(d), &count)) {
      return MakeError(ErrorCode::kParse, "array dimensions overflow", where);
    }
  }
  IMPASTO_ASSIGN_OR_RETURN(const Element name, ReadElement(m, dims.next, where));
  if (name.type != kMiInt8) return MakeError(ErrorCode::kParse, "array name missing", where);
  a.name.assign(name.data.begin(), name.data.end());
  numeric = cls >= kMxDoubleClass && cls <= kMxUint64Class && !complex;
  if (!numeric) return a;
  IMPASTO_ASSIGN_OR_RETURN(const Element real, ReadElement(m, name.next, where));
  IMPASTO_RETURN_IF_ERROR(ConvertNumeric(real, a.values, where + ": " + a.name));
  if (a.values.size() != count) {
    return MakeError(ErrorCode::kParse,
                     "holds " + std::to_string(a.values.size()) + " values, its dimensions say " +
                         std::to_string(count),
                     where + ": " + a.name);
  }
  return a;
}

}  // namespace

Result<MatArray> ReadMatArray(const fs::path& path, std::string_view name) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return MakeError(ErrorCode::kNotFound, "cannot open MAT-file", path.string());
  const std::vector<uint8_t> file((std::istreambuf_iterator<char>(f)),
                                  std::istreambuf_iterator<char>());
  return ParseMatArray(file, name, path.string());
}

Result<MatArray> ParseMatArray(Bytes b, std::string_view name, const std::string& where) {
  // Header (§1 "MAT-File Header Format"): 116 bytes text, 8 subsystem, version 0x0100,
  // endian indicator "IM" as written by a little-endian machine.
  if (b.size() < kHeaderBytes || std::memcmp(b.data(), "MATLAB", 6) != 0) {
    return MakeError(ErrorCode::kParse, "not a MATLAB MAT-file", where);
  }
  if (b[126] == 'M' && b[127] == 'I') {
    return MakeError(ErrorCode::kUnsupported, "big-endian MAT-files are not supported", where);
  }
  const uint16_t version = static_cast<uint16_t>(b[124] | b[125] << 8);
  if (b[126] != 'I' || b[127] != 'M' || version != 0x0100) {
    return MakeError(ErrorCode::kUnsupported,
                     "only level-5 MAT-files are supported (v7.3/HDF5 files are not; save "
                     "with -v7)",
                     where);
  }
  size_t pos = kHeaderBytes;
  while (pos < b.size()) {
    IMPASTO_ASSIGN_OR_RETURN(const Element e, ReadElement(b, pos, where));
    pos = e.next;
    std::vector<uint8_t> inflated;
    Bytes matrix;
    if (e.type == kMiCompressed) {
      IMPASTO_ASSIGN_OR_RETURN(inflated, Inflate(e.data, where));
      IMPASTO_ASSIGN_OR_RETURN(const Element inner, ReadElement(Bytes(inflated), 0, where));
      if (inner.type != kMiMatrix) continue;
      matrix = inner.data;
    } else if (e.type == kMiMatrix) {
      matrix = e.data;
    } else {
      continue;
    }
    bool numeric = false;
    IMPASTO_ASSIGN_OR_RETURN(MatArray a, ParseMatrix(matrix, where, numeric));
    if (!name.empty() && a.name != name) continue;
    if (!numeric) {
      if (name.empty()) continue;
      return MakeError(ErrorCode::kUnsupported,
                       "variable is not a real numeric array", where + ": " + a.name);
    }
    return a;
  }
  return MakeError(ErrorCode::kNotFound,
                   name.empty() ? std::string("no numeric array in the file")
                                : "no variable named '" + std::string(name) + "'",
                   where);
}

Result<ImageF> ReadDiligentNormals(const fs::path& path) {
  IMPASTO_ASSIGN_OR_RETURN(const MatArray a, ReadMatArray(path));
  const std::string where = path.string() + ": " + a.name;
  if (a.dims.size() != 3 || a.dims[2] != 3 || a.dims[0] <= 0 || a.dims[1] <= 0) {
    return MakeError(ErrorCode::kParse, "expected an H×W×3 array of normals", where);
  }
  const int h = a.dims[0];
  const int w = a.dims[1];
  ImageF normals(w, h, 3);
  for (int c = 0; c < 3; ++c) {
    for (int x = 0; x < w; ++x) {
      for (int y = 0; y < h; ++y) {
        // Column-major: (row y, column x, component c) at y + H·(x + W·c).
        const double v = a.values[static_cast<size_t>(y) +
                                  static_cast<size_t>(h) * (static_cast<size_t>(x) +
                                                            static_cast<size_t>(w) * c)];
        if (!std::isfinite(v)) {
          return MakeError(ErrorCode::kOutOfRange,
                           "NaN/Inf at row " + std::to_string(y + 1) + ", column " +
                               std::to_string(x + 1),
                           where);
        }
        normals.at(x, y, c) = static_cast<float>(v);
      }
    }
  }
  return normals;
}

}  // namespace impasto::imaging
