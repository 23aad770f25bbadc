#include "calib/lp_file.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "common/atomic_file.h"

namespace impasto::calib {

std::string LpText(const std::vector<LpEntry>& entries) {
  std::string out = std::to_string(entries.size()) + "\n";
  char line[64];
  for (const LpEntry& e : entries) {
    std::snprintf(line, sizeof line, " %.6f %.6f %.6f\n", e.direction.x(), e.direction.y(),
                  e.direction.z());
    out += e.file + line;
  }
  return out;
}

Status WriteLpFile(const std::vector<LpEntry>& entries, const std::filesystem::path& path) {
  return WriteFileAtomically(path, LpText(entries));
}

namespace {

// What std::isspace (and so operator>> on a string) counts as whitespace in the C locale.
constexpr const char* kSpace = " \t\n\v\f\r";
constexpr double kMaxImages = 10000;

bool ParseDouble(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}

}  // namespace

Result<std::vector<LpEntry>> ParseLp(const std::string& text, const std::string& where) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  long count = -1;
  std::vector<LpEntry> out;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string at = where + ":" + std::to_string(line_no);
    std::istringstream ls(line);
    std::vector<std::string> tok;
    for (std::string t; ls >> t;) tok.push_back(t);
    if (tok.empty()) continue;
    if (count < 0) {
      double c = 0.0;
      // The upper bound keeps the cast to long defined (a count of 1e300 was undefined
      // behaviour); it is imaging/rti_lp.cpp's limit too.
      if (tok.size() != 1 || !ParseDouble(tok[0], &c) || c < 1 || c > kMaxImages ||
          c != std::floor(c)) {
        return MakeError(ErrorCode::kParse, "first line must be the number of images", at);
      }
      count = static_cast<long>(c);
      continue;
    }
    if (static_cast<long>(out.size()) == count) {
      return MakeError(ErrorCode::kParse,
                       "more lines than the count " + std::to_string(count) + " on line 1", at);
    }
    if (tok.size() < 4) {
      return MakeError(ErrorCode::kParse, "expected \"file x y z\"", at);
    }
    Eigen::Vector3d d;
    for (int k = 0; k < 3; ++k) {
      if (!ParseDouble(tok[tok.size() - 3 + k], &d[k])) {
        return MakeError(ErrorCode::kParse,
                         "coordinate \"" + tok[tok.size() - 3 + k] + "\" is not a number", at);
      }
    }
    const double norm = d.norm();
    if (!std::isfinite(norm) || norm < 1e-9) {
      return MakeError(ErrorCode::kParse, "the light direction is zero or not finite", at);
    }
    // The name is the line up to the first of the three trailing numbers, trimmed.  The
    // whitespace is the tokenizer's (operator>>: also \r, \v, \f), or a line the tokens
    // split at a '\r' left no name and substr threw.
    std::string name = line;
    for (int k = 0; k < 3; ++k) {
      name = name.substr(0, name.find_last_not_of(kSpace) + 1);
      name = name.substr(0, name.find_last_of(kSpace) + 1);
    }
    name = name.substr(name.find_first_not_of(kSpace));
    name = name.substr(0, name.find_last_not_of(kSpace) + 1);
    out.push_back(LpEntry{name, d / norm});
  }
  if (count < 0) return MakeError(ErrorCode::kParse, "empty .lp file", where);
  if (static_cast<long>(out.size()) != count) {
    return MakeError(ErrorCode::kParse,
                     "line 1 announces " + std::to_string(count) + " images but " +
                         std::to_string(out.size()) + " follow",
                     where);
  }
  return out;
}

Result<std::vector<LpEntry>> ReadLpFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kNotFound, "cannot open the .lp file", path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseLp(ss.str(), path.string());
}

}  // namespace impasto::calib
