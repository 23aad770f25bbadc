// RigClient's machinery (internal to impasto_rig): transport ownership, the reader and
// supervisor threads, retransmission with an adaptive timeout, the event queue.
#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "protocol/frame.h"
#include "rig/clock_sync.h"
#include "rig/rig_client.h"
#include "rig/transport.h"

namespace impasto::rig {

class RigClient::Impl {
 public:
  explicit Impl(RigOptions options);
  ~Impl();

  Status Open();  // opens the transport and starts the threads
  // Sends a command and waits for its reply (ACK, a reply message or a NAK as an Error).
  // `sent_us`/`recv_us` get the host times of the answered attempt's send and the reply, and
  // `first_try` whether that was the first attempt (Karn: only those give clean RTT samples).
  Result<impasto_frame> Command(uint8_t msg_id, const uint8_t* payload, size_t len,
                                int64_t* sent_us = nullptr, int64_t* recv_us = nullptr,
                                bool* first_try = nullptr);
  // The owner (the daemon's loop, the CLI) is making progress: the supervisor keeps the
  // controller armed only while this was called within options_.owner_timeout.
  void Alive() { last_owner_us_ = HostNowUs(); }
  Result<Identity> Identify();
  Result<ControllerStatus> Status_();
  Result<uint32_t> Heartbeat();

  std::optional<RigEvent> PopEvent(std::chrono::milliseconds timeout);
  LinkStats Stats() const;
  std::optional<int64_t> McuToHostUs(uint32_t ticks) const;
  Identity identity() const;
  bool connected() const { return connected_.load(); }
  void SetHeartbeat(bool enabled) { heartbeat_ = enabled; }

 private:
  struct Pending {
    bool answered = false;
    bool reset = false;  // the controller restarted (STARTING) before answering
    uint8_t msg_id = 0;
    impasto_frame reply{};
    int64_t recv_us = 0;
    std::vector<uint8_t> bytes;  // the encoded frame, for retransmission
  };
  void ReaderLoop();
  void SupervisorLoop();
  void OnFrame(const impasto_frame& f);
  void OnEvent(const impasto_frame& f);
  void PushEvent(RigEvent e);
  void UpdateRto(double rtt_ms);
  Status Reopen();
  // Re-sends every unanswered command in flight, oldest first (go-back-N: the controller
  // executes only the next expected seq, so the frames after a lost one were dropped too).
  // `before` limits it to commands sent before that seq (fast retransmit); 0: all.
  void Retransmit(uint16_t before);

  RigOptions options_;
  mutable std::mutex mu_;  // everything below except the atomics and the transport
  std::condition_variable reply_cv_;
  std::condition_variable window_cv_;
  std::condition_variable event_cv_;
  std::map<uint16_t, Pending> pending_;
  std::deque<uint16_t> order_;  // seqs of pending_ in the order they were first sent
  size_t reserved_ = 0;         // window slots taken by callers about to send
  uint16_t next_seq_ = 1;
  int64_t last_go_back_us_ = 0;
  std::deque<RigEvent> events_;
  std::optional<uint16_t> expected_event_seq_;
  LinkStats stats_;
  bool rtt_valid_ = false;
  double rttvar_ms_ = 0;
  ClockSync clock_;
  Identity identity_;
  bool need_identify_ = false;

  // Guards transport_ replacement and every write, and is held from a command's seq
  // allocation to its first write, so frames leave in seq order.  Lock order: transport_mu_
  // before mu_.
  std::mutex transport_mu_;
  std::shared_ptr<Transport> transport_;
  std::atomic<bool> connected_{false};
  std::atomic<bool> stop_{false};
  std::atomic<bool> heartbeat_{true};
  std::atomic<int64_t> last_owner_us_{0};
  std::mutex stop_mu_;
  std::condition_variable stop_cv_;
  std::thread reader_;
  std::thread supervisor_;
};

}  // namespace impasto::rig
