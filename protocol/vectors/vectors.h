// Loader for the golden vector files, shared by the protocol, firmware and rig tests (C++
// test code only; the C library does not depend on it).
#pragma once

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "common/result.h"
#include "protocol/frame.h"
#include "protocol/messages.h"

namespace impasto::protocol_vectors {

struct Vector {
  std::string name;
  int seq = -1;     // -1 for bad_frames.txt lines
  int msg_id = -1;
  std::string fields;  // "a=1;b=2" or "-"
  std::vector<uint8_t> bytes;
  std::string expect;  // reply for commands, verdict for bad frames, "" otherwise
};

inline Result<std::vector<uint8_t>> ParseHex(const std::string& hex, const std::string& where) {
  if (hex.size() % 2 != 0) return MakeError(ErrorCode::kParse, "odd number of hex digits", where);
  std::vector<uint8_t> out;
  for (size_t i = 0; i < hex.size(); i += 2) {
    char* end = nullptr;
    std::string byte = hex.substr(i, 2);
    unsigned long v = std::strtoul(byte.c_str(), &end, 16);
    if (end != byte.c_str() + 2) {
      return MakeError(ErrorCode::kParse, "bad hex byte '" + byte + "'", where);
    }
    out.push_back(static_cast<uint8_t>(v));
  }
  return out;
}

// The frames.txt line "# schema_hash 0xHHHHHHHH protocol_version N": the schema and the
// version the vectors were generated from (generate.py's docstring).
struct SchemaPin {
  uint32_t schema_hash = 0;
  int protocol_version = 0;
};

inline Result<SchemaPin> LoadSchemaPin(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot open vector file", path.string());
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.rfind("# schema_hash ", 0) != 0) continue;
    std::istringstream ss(line.substr(2));
    std::string key_hash, hash, key_version;
    SchemaPin pin;
    ss >> key_hash >> hash >> key_version >> pin.protocol_version;
    char* end = nullptr;
    unsigned long v = std::strtoul(hash.c_str(), &end, 16);
    if (!ss || key_version != "protocol_version" || hash.rfind("0x", 0) != 0 || *end != '\0' ||
        v > 0xFFFFFFFFul) {
      return MakeError(ErrorCode::kParse,
                       "expected '# schema_hash 0xHHHHHHHH protocol_version N'",
                       path.string() + ":" + std::to_string(line_no));
    }
    pin.schema_hash = static_cast<uint32_t>(v);
    return pin;
  }
  return MakeError(ErrorCode::kNotFound,
                   "no '# schema_hash' line: regenerate with protocol/vectors/generate.py",
                   path.string());
}

// Lines: "name seq id fields hex [expect]" (frames.txt) or "name hex verdict" (bad_frames);
// '#' lines (the schema pin among them) are skipped.
inline Result<std::vector<Vector>> Load(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot open vector file", path.string());
  std::vector<Vector> out;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    std::vector<std::string> tok;
    for (std::string t; ss >> t;) tok.push_back(t);
    std::string where = path.string() + ":" + std::to_string(line_no);
    Vector v;
    v.name = tok.empty() ? "" : tok[0];
    if (tok.size() == 3) {
      IMPASTO_ASSIGN_OR_RETURN(v.bytes, ParseHex(tok[1], where));
      v.expect = tok[2];
    } else if (tok.size() == 5 || tok.size() == 6) {
      v.seq = std::stoi(tok[1]);
      v.msg_id = std::stoi(tok[2], nullptr, 16);
      v.fields = tok[3];
      IMPASTO_ASSIGN_OR_RETURN(v.bytes, ParseHex(tok[4], where));
      if (tok.size() == 6) v.expect = tok[5];
    } else {
      return MakeError(ErrorCode::kParse, "expected 3, 5 or 6 fields", where);
    }
    out.push_back(std::move(v));
  }
  return out;
}

// A decoded payload as "name=value;..." in schema order ("-" when field-less, "?" when the
// payload does not decode), expanded from messages.def like the codecs themselves.
inline std::string FieldsText(const impasto_frame& f) {
  std::ostringstream s;
  bool ok = false;
  switch (f.msg_id) {
#define IMPASTO_VEC_FIELD(type, fname, unit) s << #fname << '=' << uint64_t(m.fname) << ';';
#define IMPASTO_VEC_CASE(NAME, name, id, dir, FIELDS)                 \
  case id: {                                                          \
    impasto_msg_##name m;                                             \
    ok = impasto_decode_##name(f.payload, f.payload_len, &m);         \
    if (ok) { FIELDS(IMPASTO_VEC_FIELD) }                             \
    break;                                                            \
  }
    IMPASTO_MESSAGES(IMPASTO_VEC_CASE)
#undef IMPASTO_VEC_CASE
#undef IMPASTO_VEC_FIELD
    default:
      break;
  }
  if (!ok) return "?";
  std::string text = s.str();
  if (text.empty()) return "-";
  text.pop_back();
  return text;
}

}  // namespace impasto::protocol_vectors
