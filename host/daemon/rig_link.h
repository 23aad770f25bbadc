// The daemon's side of the lamp controller, on a thread of its own, so the event loop never
// blocks on it: connecting (a mute controller takes seconds per attempt), reading its state,
// taking its events and switching lamps off on request all happen here; the loop reads a
// snapshot and posts requests.  The job worker talks to the client directly (every command
// has bounded retries) and watches `disturbances()` to learn that an event (an MCU reset, a
// shutdown, a lost link) happened during its step.  The sequencer's own events (STEP_DONE,
// SEQUENCE_DONE) are taken here too, since this thread drains the client's event queue, and
// are handed to the worker through WaitStepEvent().
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "rig/rig_client.h"

namespace impasto::daemon {

// Switches every lamp off: Abort (the firmware clears its sequence and manual mask), then
// SetLamp(off) for any lamp the status still shows lit.  Returns the first failure; callers
// that are already failing keep their own error.
Status LampsOff(rig::RigClient* rig);

// What the loop knows of the controller, as of the last status read.
struct ControllerSnapshot {
  bool connected = false;  // a client exists and its link is up
  bool status_known = false;
  uint8_t state = 0;  // impasto_state
  uint8_t shutdown_reason = 0;
  uint8_t shutdown_detail = 0;
  uint16_t lamp_mask = 0;
  uint8_t inputs = 0;  // IMPASTO_INPUT_* (door)
  uint8_t reset_cause = 0;
  std::string last_error;  // the last connect or status failure, "" when none
};

class RigLink {
 public:
  struct Options {
    rig::RigOptions rig;
    std::chrono::milliseconds status_period{300};
    std::chrono::milliseconds retry_period{1000};
  };
  // `note` is called on the link's thread with a one-line description of every controller
  // event (journal and log it); it must not block for long.
  RigLink(Options options, std::function<void(const std::string& event, const std::string& line)> note);
  ~RigLink();
  RigLink(const RigLink&) = delete;
  RigLink& operator=(const RigLink&) = delete;

  void Start();
  // The loop's proof of progress: the link tells the client its owner is alive only while
  // this keeps being called (a wedged loop lets the controller disarm).
  void LoopAlive();
  ControllerSnapshot Snapshot() const;
  // The client for the job worker; null while not connected.
  std::shared_ptr<rig::RigClient> client() const;
  // Counts controller events that invalidate a step in flight: STARTING (an MCU reset),
  // SHUTDOWN, a lost or re-made link.
  uint64_t disturbances() const { return disturbances_.load(); }
  // Asynchronous: Abort and every lit lamp off, as soon as the link thread gets to it.
  void RequestLampsOff();
  // Asynchronous: CLEAR_SHUTDOWN (an operator's clear-fault).  `done` gets the outcome on the
  // link's thread.
  void RequestClear(std::function<void(Status)> done);
  // Waits until the lamps-off requests posted so far were carried out, at most `timeout`.
  bool Drain(std::chrono::milliseconds timeout);

  // The sequencer's events for the job worker.  BeginSequence() forgets those still queued
  // (an earlier sequence's) and makes the link thread look at the client every 2 ms instead of
  // 20 ms until EndSequence(), so a STEP_DONE reaches the worker within a few ms.
  void BeginSequence();
  void EndSequence();
  // The next STEP_DONE or SEQUENCE_DONE, or nullopt after `timeout`.
  std::optional<rig::RigEvent> WaitStepEvent(std::chrono::milliseconds timeout);

 private:
  void Loop();
  void ConnectOnce();
  void ReadStatus();

  Options options_;
  std::function<void(const std::string&, const std::string&)> note_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::shared_ptr<rig::RigClient> client_;
  ControllerSnapshot snapshot_;
  std::deque<std::function<void()>> requests_;
  std::deque<rig::RigEvent> step_events_;  // STEP_DONE / SEQUENCE_DONE, oldest first
  std::atomic<bool> sequence_active_{false};
  uint64_t posted_ = 0, done_ = 0;
  std::atomic<uint64_t> disturbances_{0};
  std::atomic<int64_t> loop_alive_us_{0};
  std::atomic<bool> stop_{false};
  bool down_reported_ = false;
  std::thread thread_;
};

}  // namespace impasto::daemon
