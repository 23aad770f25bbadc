// `impasto rig --port PORT identify|status|dose|sequence FILE|lamp N on|off|clear` — talks to
// a lamp controller (firmware or impasto-fw-sim) through impasto_rig.
//
// The client heartbeats while the command runs; when it exits the heartbeats stop, and a
// controller left with a lamp on shuts that lamp off within 1 s (4 missed heartbeats) and
// latches HEARTBEAT_LOST.  `lamp N on --hold-ms T` therefore holds the lamp T ms and then
// switches it off itself.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>

#include "cli/command.h"
#include "protocol/names.h"
#include "rig/rig_client.h"
#include "rig/sequence_file.h"

namespace impasto::cli {
namespace {

struct RigArgs {
  std::string port;
  std::string sequence_file;
  int lamp = -1;
  std::string lamp_state;
  int hold_ms = 0;
  double timeout_s = 0;
  bool stats = false;
  int dose_lamp = -1;  // `dose --lamp N`, -1 all
  int64_t window_limit_ms = -1;  // `dose --set-window-limit-ms`
  int64_t max_on_ms = -1;
  int64_t min_off_ms = -1;
};

Status PrintIdentity(rig::RigClient& c) {
  rig::Identity id = c.identity();
  std::printf("protocol %u schema 0x%08x firmware %u board %s lamps %d max_steps %d tick_hz %u\n",
              id.protocol_version, id.schema_hash, id.firmware_version,
              id.board == IMPASTO_BOARD_STM32F405 ? "stm32f405" :
              id.board == IMPASTO_BOARD_POSIX ? "posix-sim" : "unknown",
              id.lamp_count, id.max_steps, id.tick_hz);
  return OkStatus();
}

void PrintDose(const rig::LampDose& d) {
  std::printf("lamp %d dose %u ms (max on %u ms) window %u/%u ms in %u s (ceiling %u ms) "
              "min off %u ms%s\n",
              d.lamp, d.dose_ms, d.max_on_ms, d.window_ms, d.window_limit_ms, d.window_s,
              d.window_ceiling_ms, d.min_off_ms, d.restored ? " restored" : "");
}

Status PrintStatus(rig::RigClient& c) {
  IMPASTO_ASSIGN_OR_RETURN(rig::ControllerStatus s, c.GetStatus());
  std::printf("%s\n", rig::DescribeStatus(s).c_str());
  for (int lamp = 0; lamp < static_cast<int>(IMPASTO_LAMP_COUNT); ++lamp) {
    IMPASTO_ASSIGN_OR_RETURN(rig::LampDose d, c.GetDose(lamp));
    PrintDose(d);
  }
  return OkStatus();
}

// `dose [--lamp N] [--set-window-limit-ms MS --set-max-on-ms MS --set-min-off-ms MS]`: the
// firmware's counters, and lowering its limits (it refuses anything past its ceilings).
Status Dose(rig::RigClient& c, const RigArgs& args) {
  const bool set = args.window_limit_ms >= 0 || args.max_on_ms >= 0 || args.min_off_ms >= 0;
  if (set) {
    if (args.window_limit_ms < 0 || args.max_on_ms < 0 || args.min_off_ms < 0) {
      return MakeError(ErrorCode::kInvalidArgument,
                       "give all three of --set-window-limit-ms, --set-max-on-ms and "
                       "--set-min-off-ms (see `impasto rig dose` for the current values)",
                       "dose");
    }
    rig::DoseLimit l;
    l.lamp = args.dose_lamp;
    l.window_limit_ms = static_cast<uint32_t>(args.window_limit_ms);
    l.max_on_ms = static_cast<uint32_t>(args.max_on_ms);
    l.min_off_ms = static_cast<uint32_t>(args.min_off_ms);
    IMPASTO_RETURN_IF_ERROR(c.SetDoseLimit(l));
  }
  for (int lamp = 0; lamp < static_cast<int>(IMPASTO_LAMP_COUNT); ++lamp) {
    if (args.dose_lamp >= 0 && lamp != args.dose_lamp) continue;
    IMPASTO_ASSIGN_OR_RETURN(rig::LampDose d, c.GetDose(lamp));
    PrintDose(d);
  }
  return OkStatus();
}

Status RunSequence(rig::RigClient& c, const RigArgs& args) {
  IMPASTO_ASSIGN_OR_RETURN(auto steps, rig::LoadSequenceFile(args.sequence_file));
  double worst_s = 2.0;  // margin for the link
  for (const auto& s : steps) {
    worst_s += (s.settle_ms + s.exposure_timeout_ms) / 1000.0 + s.trigger_pulse_us / 1e6;
  }
  if (args.timeout_s > 0) worst_s = args.timeout_s;
  IMPASTO_RETURN_IF_ERROR(c.LoadSequence(steps));
  while (c.PollEvent()) {
  }
  IMPASTO_RETURN_IF_ERROR(c.RunSequence(static_cast<int>(steps.size())));
  auto deadline = std::chrono::steady_clock::now() +
                  std::chrono::milliseconds(static_cast<int64_t>(worst_s * 1000));
  while (std::chrono::steady_clock::now() < deadline) {
    auto e = c.WaitEvent(std::chrono::milliseconds(100));
    if (!e) continue;
    std::printf("%s\n", e->message.c_str());
    std::fflush(stdout);
    if (e->kind == rig::RigEvent::Kind::kSequenceDone) return OkStatus();
    if (e->kind == rig::RigEvent::Kind::kShutdown) {
      return MakeError(ErrorCode::kDevice, std::string("controller shut down: ") +
                       impasto_shutdown_reason_name(e->shutdown.reason), args.port);
    }
  }
  (void)c.Abort();
  return MakeError(ErrorCode::kTimeout, "sequence did not finish in time; aborted", args.port);
}

Status SwitchLamp(rig::RigClient& c, const RigArgs& args) {
  bool on = args.lamp_state == "on";
  if (!on && args.lamp_state != "off") {
    return MakeError(ErrorCode::kInvalidArgument, "expected on or off, got '" +
                     args.lamp_state + "'", "lamp");
  }
  if (on) {
    IMPASTO_RETURN_IF_ERROR(c.Heartbeat());  // arm the controller first
  }
  IMPASTO_RETURN_IF_ERROR(c.SetLamp(args.lamp, on));
  std::printf("lamp %d %s\n", args.lamp, on ? "on" : "off");
  if (on && args.hold_ms > 0) {
    // Held by this process: it stays the controller's live owner while it waits.
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(args.hold_ms);
    while (std::chrono::steady_clock::now() < end) {
      c.Alive();
      std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(
          end - std::chrono::steady_clock::now(), std::chrono::milliseconds(100)));
    }
    IMPASTO_RETURN_IF_ERROR(c.SetLamp(args.lamp, false));
    std::printf("lamp %d off after %d ms\n", args.lamp, args.hold_ms);
  } else if (on) {
    std::fprintf(stderr, "impasto rig: note: the controller switches the lamp off about 1 s "
                         "after this command exits (heartbeat loss)\n");
  }
  return OkStatus();
}

void Run(CommandContext& ctx, const RigArgs& args, const std::string& action) {
  rig::RigOptions options;
  options.port = args.port;
  options.reconnect = false;
  auto client = rig::RigClient::Connect(options);
  if (!client.ok()) return ReportError(ctx, "rig", client.error());
  rig::RigClient& c = **client;
  Status st = OkStatus();
  if (action == "identify") st = PrintIdentity(c);
  else if (action == "status") st = PrintStatus(c);
  else if (action == "dose") st = Dose(c, args);
  else if (action == "sequence") st = RunSequence(c, args);
  else if (action == "lamp") st = SwitchLamp(c, args);
  else if (action == "clear") {
    st = c.ClearShutdown();
    if (st.ok()) std::printf("shutdown cleared\n");
  }
  if (args.stats) {
    rig::LinkStats s = c.Stats();
    std::printf("link: sent %llu received %llu retransmits %llu bad %llu naks %llu timeouts %llu "
                "event_gaps %llu rtt %.2f ms (min %.2f, srtt %.2f, rto %.1f)\n",
                (unsigned long long)s.frames_sent, (unsigned long long)s.frames_received,
                (unsigned long long)s.retransmits, (unsigned long long)s.bad_frames,
                (unsigned long long)s.naks, (unsigned long long)s.timeouts,
                (unsigned long long)s.event_gaps, s.last_rtt_ms, s.min_rtt_ms, s.srtt_ms,
                s.rto_ms);
  }
  if (!st.ok()) return ReportError(ctx, "rig", st.error());
  ctx.exit_code = 0;
}

}  // namespace

void Register_rig(CLI::App& app, CommandContext& ctx) {
  auto args = std::make_shared<RigArgs>();
  auto* rig = app.add_subcommand("rig", "Talk to the lamp controller");
  rig->add_option("--port", args->port, "/dev/ttyACM0 (or a by-id path), unix:PATH, tcp:HOST:PORT")
      ->required();
  rig->add_flag("--stats", args->stats, "Print link statistics at the end");
  rig->require_subcommand(1);
  rig->add_subcommand("identify", "Print the controller's identity (refuses a schema mismatch)")
      ->callback([&ctx, args] { Run(ctx, *args, "identify"); });
  rig->add_subcommand("status", "Print state, inputs, shutdown reason and per-lamp dose")
      ->callback([&ctx, args] { Run(ctx, *args, "status"); });
  auto* seq = rig->add_subcommand("sequence", "Load and run a JSON sequence, printing its events");
  seq->add_option("file", args->sequence_file, "Sequence JSON")
      ->required()
      ->check(CLI::ExistingFile);
  seq->add_option("--timeout-s", args->timeout_s, "Give up (and abort) after this long");
  seq->callback([&ctx, args] { Run(ctx, *args, "sequence"); });
  auto* lamp = rig->add_subcommand("lamp", "Switch one lamp: lamp N on|off");
  lamp->add_option("index", args->lamp, "Lamp 0-8")->required()->check(CLI::Range(0, 8));
  lamp->add_option("state", args->lamp_state, "on or off")->required();
  lamp->add_option("--hold-ms", args->hold_ms, "Keep it on this long, then switch it off")
      ->check(CLI::Range(0, static_cast<int>(IMPASTO_MAX_ON_MS)));
  lamp->callback([&ctx, args] { Run(ctx, *args, "lamp"); });
  auto* dose = rig->add_subcommand(
      "dose", "Print each lamp's dose counters and limits; optionally lower the limits");
  dose->add_option("--lamp", args->dose_lamp, "Only this lamp (0-8); all by default")
      ->check(CLI::Range(0, 8));
  dose->add_option("--set-window-limit-ms", args->window_limit_ms,
                   "Rolling-window budget per lamp, ms (at most the firmware's ceiling)")
      ->check(CLI::Range(int64_t{0}, int64_t{UINT32_MAX}));
  dose->add_option("--set-max-on-ms", args->max_on_ms, "Longest single switch-on, ms")
      ->check(CLI::Range(int64_t{1}, int64_t{UINT32_MAX}));
  dose->add_option("--set-min-off-ms", args->min_off_ms, "Shortest rest between switch-ons, ms")
      ->check(CLI::Range(int64_t{0}, int64_t{UINT32_MAX}));
  dose->callback([&ctx, args] { Run(ctx, *args, "dose"); });
  rig->add_subcommand("clear", "Clear a latched shutdown")
      ->callback([&ctx, args] { Run(ctx, *args, "clear"); });
}

}  // namespace impasto::cli
