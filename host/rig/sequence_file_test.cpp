// Sequence files: a good file maps to the exact masks and durations; each kind of bad
// input fails with the step and field in the error's "where".
#include "rig/sequence_file.h"

#include <gtest/gtest.h>

namespace impasto::rig {
namespace {

TEST(SequenceFile, ParsesLampsIntoMasksIncludingADarkStep) {
  auto r = ParseSequence(R"({"steps": [
      {"lamps": [0, 8], "settle_ms": 200, "trigger_pulse_us": 500, "exposure_timeout_ms": 1500},
      {"lamps": [], "settle_ms": 0, "trigger_pulse_us": 1, "exposure_timeout_ms": 1}]})",
                         "seq.json");
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_EQ(r->size(), 2u);
  EXPECT_EQ((*r)[0].lamp_mask, 0x101);
  EXPECT_EQ((*r)[0].settle_ms, 200);
  EXPECT_EQ((*r)[0].trigger_pulse_us, 500u);
  EXPECT_EQ((*r)[0].exposure_timeout_ms, 1500);
  EXPECT_EQ((*r)[1].lamp_mask, 0);
}

TEST(SequenceFile, BadInputNamesStepAndField) {
  struct Case {
    const char* json;
    const char* where;
  } cases[] = {
      {"not json", "f"},
      {R"({"steps": []})", "f: steps"},
      {R"({"steps": [{"lamps": [9], "settle_ms": 1, "trigger_pulse_us": 1,
          "exposure_timeout_ms": 1}]})", "f: steps[0]: lamps"},
      {R"({"steps": [{"lamps": [1], "settle_ms": 1, "trigger_pulse_us": 0,
          "exposure_timeout_ms": 1}]})", "f: steps[0]: trigger_pulse_us"},
      {R"({"steps": [{"lamps": [1], "trigger_pulse_us": 1, "exposure_timeout_ms": 1}]})",
       "f: steps[0]: settle_ms"},
      {R"({"steps": [{"lamps": [1], "settle_ms": 1, "trigger_pulse_us": 1,
          "exposure_timeout_ms": 1}, {"lamps": [2], "settle_ms": 10000,
          "trigger_pulse_us": 1, "exposure_timeout_ms": 10000}]})", "f: steps[1]"},
      {R"({"steps": [{"lamps": [1], "settle_ms": -5, "trigger_pulse_us": 1,
          "exposure_timeout_ms": 1}]})", "f: steps[0]: settle_ms"},
  };
  for (const auto& c : cases) {
    auto r = ParseSequence(c.json, "f");
    ASSERT_FALSE(r.ok()) << c.json;
    EXPECT_EQ(r.error().where, c.where) << r.error().ToString();
  }
}

TEST(SequenceFile, MissingFileIsNotFound) {
  auto r = LoadSequenceFile("/nonexistent/seq.json");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(r.error().where, "/nonexistent/seq.json");
}

}  // namespace
}  // namespace impasto::rig
