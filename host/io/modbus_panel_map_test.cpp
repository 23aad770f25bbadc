// protocol/modbus.md is the register map; this reads its tables and checks every row against
// the constants in modbus_panel.h, so the document and the code cannot drift apart.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "io/modbus_panel.h"
#include "protocol/messages.h"

namespace impasto::io {
namespace {

using Row = std::vector<std::string>;

std::string Trim(std::string s) {
  const auto b = s.find_first_not_of(" \t");
  const auto e = s.find_last_not_of(" \t");
  s = b == std::string::npos ? "" : s.substr(b, e - b + 1);
  if (s.size() >= 2 && s.front() == '`' && s.back() == '`') s = s.substr(1, s.size() - 2);
  return s;
}

Row Cells(const std::string& line) {
  Row cells;
  std::stringstream ss(line.substr(1));  // after the leading '|'
  std::string cell;
  while (std::getline(ss, cell, '|')) cells.push_back(Trim(cell));
  return cells;
}

std::string MapText() {
  std::ifstream in(std::string(IMPASTO_SOURCE_DIR) + "/protocol/modbus.md");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The rows of the table whose header line is exactly `header`.
std::vector<Row> Table(const std::string& text, const std::string& header) {
  std::vector<Row> rows;
  std::stringstream ss(text);
  std::string line;
  bool in_table = false;
  while (std::getline(ss, line)) {
    if (!in_table) {
      if (line == header) {
        in_table = true;
        std::getline(ss, line);  // the |---| separator
      }
      continue;
    }
    if (line.empty() || line[0] != '|') break;
    rows.push_back(Cells(line));
  }
  return rows;
}

TEST(ModbusPanelMapTest, RegisterTableMatchesTheCodeRowByRow) {
  const std::vector<Row> rows =
      Table(MapText(), "| addr | name | access | type | units | word | meaning |");
  ASSERT_EQ(rows.size(), static_cast<size_t>(kRegisterCount)) << "protocol/modbus.md";
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    const RegisterInfo& info = kRegisterMap[i];
    SCOPED_TRACE("register " + std::to_string(i));
    ASSERT_GE(r.size(), 7u);
    EXPECT_EQ(std::stoi(r[0]), info.address);
    EXPECT_EQ(info.address, static_cast<int>(i));
    EXPECT_EQ(r[1], info.name);
    EXPECT_EQ(r[2], info.access == RegisterAccess::kRead ? "R" : "RW");
    EXPECT_EQ(r[3], info.type);
    EXPECT_EQ(r[4], info.units);
    EXPECT_EQ(r[5], info.word);
  }
  // A u32 is a high row followed by its low row, named alike.
  for (size_t i = 0; i < rows.size(); ++i) {
    if (kRegisterMap[i].word != "high") continue;
    ASSERT_LT(i + 1, rows.size());
    std::string base(kRegisterMap[i].name);
    base.resize(base.size() - 3);  // "_hi"
    EXPECT_EQ(kRegisterMap[i].name, base + "_hi");
    EXPECT_EQ(kRegisterMap[i + 1].name, base + "_lo");
    EXPECT_EQ(kRegisterMap[i + 1].word, "low");
  }
}

TEST(ModbusPanelMapTest, NamedConstantsSitAtTheirDocumentedAddresses) {
  const std::vector<std::pair<int, std::string_view>> named = {
      {kRegMapVersion, "map_version"},
      {kRegBoothState, "booth_state"},
      {kRegHeartbeat, "heartbeat"},
      {kRegCurrentLamp, "current_lamp"},
      {kRegLastError, "last_error"},
      {kRegJobsCompletedHi, "jobs_completed_hi"},
      {kRegJobsFailedHi, "jobs_failed_hi"},
      {kRegJobsQueued, "jobs_queued"},
      {kRegProgressPermille, "progress_permille"},
      {kRegUptimeHi, "uptime_s_hi"},
      {kRegControllerState, "controller_state"},
      {kRegControllerReason, "controller_reason"},
      {kRegDoorState, "door_state"},
      {kRegArtworkDoseHi, "artwork_dose_lux_s_hi"},
      {kRegArtworkBudgetHi, "artwork_budget_lux_s_hi"},
      {kRegFaultCause, "fault_cause"},
      {kRegJobsInterrupted, "jobs_interrupted"},
      {kRegLastArchiveHi, "last_archive_ms_hi"},
      {kRegCommand, "command"},
      {kRegCommandArg, "command_arg"},
      {kRegLastCommandResult, "last_command_result"},
      {kRegCommandCount, "command_count"}};
  for (const auto& [address, name] : named)
    EXPECT_EQ(kRegisterMap[static_cast<size_t>(address)].name, name);
  // Only the command pair is writable.
  for (const RegisterInfo& info : kRegisterMap) {
    EXPECT_EQ(info.access == RegisterAccess::kReadWrite,
              info.address == kRegCommand || info.address == kRegCommandArg)
        << info.name;
  }
  EXPECT_NE(MapText().find("this table's version, " + std::to_string(kRegisterMapVersion)),
            std::string::npos);
}

TEST(ModbusPanelMapTest, CommandCodesAndCoilsMatchTheCommandTable) {
  const std::vector<std::pair<PanelCommand, std::string>> commands = {
      {PanelCommand::kStart, "start"},
      {PanelCommand::kStop, "stop"},
      {PanelCommand::kPause, "pause"},
      {PanelCommand::kResume, "resume"},
      {PanelCommand::kResumeInterrupted, "resume_interrupted"},
      {PanelCommand::kClearFault, "clear_fault"}};
  const std::string text = MapText();
  const std::vector<Row> rows = Table(text, "| code | command | coil | arg | meaning |");
  ASSERT_EQ(rows.size(), commands.size());
  ASSERT_EQ(commands.size(), static_cast<size_t>(kMaxCommandCode));
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(std::stoi(rows[i][0]), static_cast<int>(commands[i].first));
    EXPECT_EQ(rows[i][1], commands[i].second);
    EXPECT_EQ(std::stoi(rows[i][2]), static_cast<int>(commands[i].first) - 1);  // coil = code - 1
  }
  const std::vector<Row> coils = Table(text, "| addr | name | command |");
  ASSERT_EQ(coils.size(), static_cast<size_t>(kCoilCount));
  const std::vector<std::pair<int, std::string>> coil_names = {
      {kCoilStartRequest, "start_request"},
      {kCoilStopRequest, "stop_request"},
      {kCoilPauseRequest, "pause_request"},
      {kCoilResumeRequest, "resume_request"},
      {kCoilResumeInterruptedRequest, "resume_interrupted_request"},
      {kCoilClearFaultRequest, "clear_fault_request"}};
  for (const auto& [address, name] : coil_names) {
    const Row& r = coils[static_cast<size_t>(address)];
    EXPECT_EQ(std::stoi(r[0]), address);
    EXPECT_EQ(r[1], name);
    EXPECT_EQ(r[2], std::to_string(address + 1) + " `" +
                        commands[static_cast<size_t>(address)].second + "`");
  }
}

TEST(ModbusPanelMapTest, ResultFaultAndStateCodesMatchTheirTables) {
  const std::string text = MapText();
  const std::vector<std::pair<PanelResult, std::string>> results = {
      {PanelResult::kAccepted, "accepted"},
      {PanelResult::kUnknownCommand, "unknown_command"},
      {PanelResult::kBadArgument, "bad_argument"},
      {PanelResult::kWrongState, "wrong_state"},
      {PanelResult::kBusy, "busy"},
      {PanelResult::kInFault, "in_fault"},
      {PanelResult::kUnsupported, "unsupported"},
      {PanelResult::kFailed, "failed"},
      {PanelResult::kTimedOut, "timed_out"}};
  const std::vector<Row> rows = Table(text, "| code | result | set by | meaning |");
  ASSERT_EQ(rows.size(), results.size());
  for (size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(std::stoi(rows[i][0]), static_cast<int>(results[i].first));
    EXPECT_EQ(rows[i][1], results[i].second);
  }
  const std::vector<std::pair<FaultCause, std::string>> causes = {
      {FaultCause::kNone, "none"},
      {FaultCause::kControllerUnreachable, "controller_unreachable"},
      {FaultCause::kControllerShutdown, "controller_shutdown"},
      {FaultCause::kRepeatedFailure, "repeated_failure"}};
  const std::vector<Row> fault_rows = Table(text, "| code | cause | meaning |");
  ASSERT_EQ(fault_rows.size(), causes.size());
  for (size_t i = 0; i < causes.size(); ++i) {
    EXPECT_EQ(std::stoi(fault_rows[i][0]), static_cast<int>(causes[i].first));
    EXPECT_EQ(fault_rows[i][1], causes[i].second);
  }
  const std::vector<Row> states = Table(text, "| code | state |");
  ASSERT_EQ(states.size(), 7u);
  EXPECT_EQ(std::stoi(states[5][0]), static_cast<int>(BoothState::kPaused));
  EXPECT_EQ(std::stoi(states[6][0]), static_cast<int>(BoothState::kDoorOpen));
  EXPECT_EQ(states[6][1].rfind("door open", 0), 0u) << states[6][1];
  // The controller's values are the lamp-controller protocol's own (protocol/messages.h).
  const std::vector<Row> controller =
      Table(text, "| `controller_state` | | `controller_reason` | |");
  ASSERT_EQ(controller.size(), 11u);
  EXPECT_EQ(std::stoi(controller[IMPASTO_STATE_SHUTDOWN][0]), IMPASTO_STATE_SHUTDOWN);
  EXPECT_EQ(controller[IMPASTO_STATE_SHUTDOWN][1], "shutdown (latched)");
  EXPECT_EQ(std::stoi(controller[6][0]), kControllerStateUnknown);
  EXPECT_EQ(std::stoi(controller[IMPASTO_SHUTDOWN_DOOR_OPEN][2]), IMPASTO_SHUTDOWN_DOOR_OPEN);
  EXPECT_EQ(controller[IMPASTO_SHUTDOWN_DOOR_OPEN][3], "door open");
  EXPECT_EQ(std::stoi(controller[IMPASTO_SHUTDOWN_UNKNOWN_RESET][2]),
            IMPASTO_SHUTDOWN_UNKNOWN_RESET);
  EXPECT_EQ(controller[IMPASTO_SHUTDOWN_LAMP_STUCK_ON][3], "lamp stuck on");
}

}  // namespace
}  // namespace impasto::io
