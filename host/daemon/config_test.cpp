// Config parsing: every bad key is named; defaults and overrides are what docs/daemon.md says.
#include "daemon/config.h"

#include <gtest/gtest.h>

namespace impasto::daemon {
namespace {

const char* kMinimal = R"({"rig": "unix:/run/fw.sock", "camera": "sim:stack",
  "calibration": "bundles", "spool": "spool", "output": "out"})";

std::string With(const std::string& extra) {
  std::string s = kMinimal;
  s.pop_back();
  return s + ", " + extra + "}";
}

Error ParseError(const std::string& text) {
  auto c = ParseConfig(text, "booth.json", "/srv/booth");
  EXPECT_FALSE(c.ok());
  return c.ok() ? Error{} : c.error();
}

TEST(Config, MinimalFileGetsDocumentedDefaultsAndRelativePathsResolveAgainstItsFolder) {
  auto c = ParseConfig(kMinimal, "booth.json", "/srv/booth");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(c->rig, "unix:/run/fw.sock");
  EXPECT_EQ(c->camera, "sim:/srv/booth/stack");
  EXPECT_EQ(c->calibration, "/srv/booth/bundles");
  EXPECT_EQ(c->spool, "/srv/booth/spool");
  // The panel is on by default, on loopback only, writable from the local host only.
  EXPECT_EQ(c->modbus_address, "127.0.0.1");
  EXPECT_EQ(c->modbus_port, 1502);
  EXPECT_EQ(c->modbus_allow_write, (std::vector<std::string>{"127.0.0.1/32", "::1/128"}));
  EXPECT_EQ(c->modbus_max_connections, 16);
  EXPECT_EQ(c->modbus_idle_timeout_s, 60);
  EXPECT_EQ(c->heartbeat_ms, 250);
  EXPECT_TRUE(c->auto_run);
  EXPECT_EQ(TimingFor(*c, "TOP").settle_ms, 200);
  EXPECT_FALSE(c->BudgetLuxH("rembrandt_1642").has_value());  // no budget unless configured
  EXPECT_EQ(c->fault_latch_after, 2);
  EXPECT_DOUBLE_EQ(c->min_free_mb, 256.0);
  EXPECT_EQ(c->frame_retries, 2);
}

TEST(Config, UnknownTopLevelKeyIsNamed) {
  const Error e = ParseError(With(R"("heartbeet_ms": 100)"));
  EXPECT_EQ(e.where, "booth.json: heartbeet_ms");
  EXPECT_NE(e.message.find("unknown key"), std::string::npos);
}

TEST(Config, UnknownNestedKeysAreNamedWithTheirPath) {
  EXPECT_EQ(ParseError(With(R"("modbus": {"adress": "0.0.0.0"})")).where, "booth.json: modbus: adress");
  EXPECT_EQ(ParseError(With(R"("lamps": {"TOP": {"settle": 5}})")).where, "booth.json: lamps.TOP: settle");
}

TEST(Config, WrongTypesAndRangesAreNamed) {
  EXPECT_EQ(ParseError(With(R"("heartbeat_ms": "fast")")).where, "booth.json: heartbeat_ms");
  // 400 ms would trip the firmware's 4 × 250 ms heartbeat watchdog only sometimes: refused.
  const Error e = ParseError(With(R"("heartbeat_ms": 400)"));
  EXPECT_EQ(e.code, ErrorCode::kOutOfRange);
  EXPECT_EQ(e.where, "booth.json: heartbeat_ms");
  EXPECT_EQ(ParseError(With(R"("modbus": {"port": 70000})")).where, "booth.json: modbus: port");
  EXPECT_EQ(ParseError(With(R"("max_saturated_fraction": 1.5)")).where,
            "booth.json: max_saturated_fraction");
  EXPECT_EQ(ParseError(With(R"("auto_run": 1)")).where, "booth.json: auto_run");
}

TEST(Config, ModbusKeysAreReadAndAnAllowListEntryIsCheckedAsTheServerReadsIt) {
  auto c = ParseConfig(With(R"("modbus": {"address": "::", "port": 0,
      "allow_write": ["10.20.0.0/16", "192.168.1.7", "fd00::/8"],
      "max_connections": 4, "idle_timeout_s": 600})"), "booth.json", "");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(c->modbus_address, "::");
  EXPECT_EQ(c->modbus_port, 0);  // no panel
  EXPECT_EQ(c->modbus_allow_write,
            (std::vector<std::string>{"10.20.0.0/16", "192.168.1.7", "fd00::/8"}));
  EXPECT_EQ(c->modbus_max_connections, 4);
  EXPECT_EQ(c->modbus_idle_timeout_s, 600);
  // An empty list is a read-only panel, not the default.
  c = ParseConfig(With(R"("modbus": {"allow_write": []})"), "booth.json", "");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_TRUE(c->modbus_allow_write.empty());

  const Error host_bits = ParseError(With(R"("modbus": {"allow_write": ["127.0.0.1", "10.0.0.1/8"]})"));
  EXPECT_EQ(host_bits.where, "booth.json: modbus: allow_write[1]");
  EXPECT_NE(host_bits.message.find("10.0.0.1/8"), std::string::npos);
  EXPECT_EQ(ParseError(With(R"("modbus": {"allow_write": "127.0.0.1"})")).where,
            "booth.json: modbus: allow_write");
  EXPECT_EQ(ParseError(With(R"("modbus": {"allow_write": [127]})")).where,
            "booth.json: modbus: allow_write[0]");
  EXPECT_EQ(ParseError(With(R"("modbus": {"address": "localhost"})")).where,
            "booth.json: modbus: address");
  EXPECT_EQ(ParseError(With(R"("modbus": {"max_connections": 0})")).where,
            "booth.json: modbus: max_connections");
  EXPECT_EQ(ParseError(With(R"("modbus": {"idle_timeout_s": 0})")).where,
            "booth.json: modbus: idle_timeout_s");
}

TEST(Config, MissingRequiredKeyAndBadCameraAreNamed) {
  EXPECT_EQ(ParseError(R"({"camera": "sim:s", "calibration": "b", "spool": "s", "output": "o"})").where,
            "booth.json: rig");
  const Error e = ParseError(R"({"rig": "unix:x", "camera": "usb:0", "calibration": "b",
                                 "spool": "s", "output": "o"})");
  EXPECT_EQ(e.where, "booth.json: camera");
  EXPECT_EQ(ParseError("{not json").code, ErrorCode::kParse);
}

TEST(Config, LampEntryOverridesOnlyWhatItNamesOnTopOfTheDefault) {
  auto c = ParseConfig(With(R"("lamps": {"AZ090": {"exposure_ms": 40},
                                         "default": {"settle_ms": 30, "exposure_ms": 10}})"),
                       "booth.json", "");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(TimingFor(*c, "TOP").settle_ms, 30);
  EXPECT_EQ(TimingFor(*c, "TOP").exposure_ms, 10);
  EXPECT_EQ(TimingFor(*c, "AZ090").settle_ms, 30);  // from the default, given after it
  EXPECT_EQ(TimingFor(*c, "AZ090").exposure_ms, 40);
}

TEST(Config, LampOnTimeBeyondTheControllersTwentySecondLimitIsRefused) {
  const Error e = ParseError(With(R"("lamps": {"TOP": {"settle_ms": 15000, "exposure_ms": 5000}})"));
  EXPECT_EQ(e.where, "booth.json: lamps.TOP");
  EXPECT_EQ(e.code, ErrorCode::kOutOfRange);
}

TEST(Config, ArtworkBudgetOverridesTheDefaultAndOthersGetTheDefault) {
  auto c = ParseConfig(With(R"("dose_budget": {"default_lux_h": 50,
                                               "artworks": {"rembrandt_1642": 12.5}})"),
                       "booth.json", "");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_DOUBLE_EQ(*c->BudgetLuxH("rembrandt_1642"), 12.5);
  EXPECT_DOUBLE_EQ(*c->BudgetLuxH("vermeer"), 50.0);
  // Per-artwork budgets without a default: the others have none.
  c = ParseConfig(With(R"("dose_budget": {"artworks": {"rembrandt_1642": 12.5}})"), "booth.json",
                  "");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_FALSE(c->BudgetLuxH("vermeer").has_value());
}

TEST(Config, BadDoseBudgetsAreNamedWithTheirPath) {
  EXPECT_EQ(ParseError(With(R"("dose_budget": {"default_lux_h": 0})")).where,
            "booth.json: dose_budget: default_lux_h");
  EXPECT_EQ(ParseError(With(R"("dose_budget": {"default_lux_h": "50"})")).where,
            "booth.json: dose_budget: default_lux_h");
  EXPECT_EQ(ParseError(With(R"("dose_budget": {"default": 50})")).where,
            "booth.json: dose_budget: default");
  const Error e = ParseError(With(R"("dose_budget": {"artworks": {"vermeer": -3}})"));
  EXPECT_EQ(e.where, "booth.json: dose_budget: artworks.vermeer");
  EXPECT_EQ(e.code, ErrorCode::kOutOfRange);
  EXPECT_EQ(ParseError(With(R"("dose_budget": {"artworks": ["vermeer"]})")).where,
            "booth.json: dose_budget: artworks");
  EXPECT_EQ(ParseError(With(R"("dose_budget": 50)")).where, "booth.json: dose_budget");
}

TEST(Config, FaultLatchFreeSpaceAndFrameRetriesAreReadAndRangeChecked) {
  auto c = ParseConfig(With(R"("fault_latch_after": 3, "min_free_mb": 0, "frame_retries": 5)"),
                       "booth.json", "");
  ASSERT_TRUE(c.ok()) << c.error().ToString();
  EXPECT_EQ(c->fault_latch_after, 3);
  EXPECT_DOUBLE_EQ(c->min_free_mb, 0.0);
  EXPECT_EQ(c->frame_retries, 5);
  EXPECT_EQ(ParseError(With(R"("fault_latch_after": 0)")).where, "booth.json: fault_latch_after");
  EXPECT_EQ(ParseError(With(R"("fault_latch_after": 1.5)")).where, "booth.json: fault_latch_after");
  EXPECT_EQ(ParseError(With(R"("min_free_mb": -1)")).where, "booth.json: min_free_mb");
  EXPECT_EQ(ParseError(With(R"("frame_retries": 6)")).where, "booth.json: frame_retries");
}

}  // namespace
}  // namespace impasto::daemon
