// Modbus TCP operator-panel server (libmodbus 3.1.6), register map in protocol/modbus.md.
//
// One server thread multiplexes the listening socket and every panel connection with
// select(), the pattern libmodbus documents for several TCP clients (modbus_set_socket, then
// modbus_receive/modbus_reply per readable socket).  The thread copies the published snapshot
// into the libmodbus mapping under a short lock right before each reply, so a slow panel never
// holds the lock while the network is busy and Publish() never waits on a socket.
#include "io/modbus_panel.h"

#include <array>
#include <atomic>
#include <mutex>
#include <string>
#include <thread>

#if IMPASTO_WITH_MODBUS
#include <arpa/inet.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fcntl.h>

#include <cerrno>
#endif

namespace impasto::io {

uint16_t PanelErrorCode(ErrorCode code) { return static_cast<uint16_t>(static_cast<int>(code) + 1); }

struct ModbusPanel::Impl {
  std::mutex mu;
  std::array<uint16_t, kRegisterCount> registers{};
  std::vector<PanelCommand> commands;

  std::atomic<bool> stop{false};
  std::atomic<int> bound_port{0};
  std::thread thread;
#if IMPASTO_WITH_MODBUS
  modbus_t* ctx = nullptr;
  modbus_mapping_t* mapping = nullptr;
  int listen_fd = -1;
  int wake_fds[2] = {-1, -1};  // Stop() writes to [1] so select() returns at once

  void Serve();
  bool ServeOne(int fd);
  void Release();
#endif
};

namespace {

std::string Where(const std::string& address, int port) {
  return "modbus tcp " + address + ":" + std::to_string(port);
}

}  // namespace

ModbusPanel::ModbusPanel() : impl_(std::make_unique<Impl>()) {
  impl_->registers[kRegMapVersion] = kRegisterMapVersion;
}

ModbusPanel::~ModbusPanel() { Stop(); }

int ModbusPanel::port() const { return impl_->bound_port.load(); }

Status ModbusPanel::Publish(const PanelState& state) {
  if (state.current_lamp < -1 || state.current_lamp > 65533) {
    return MakeError(ErrorCode::kOutOfRange,
                     "current_lamp " + std::to_string(state.current_lamp) +
                         " is not -1 (off) or a lamp index 0..65533",
                     "PanelState.current_lamp");
  }
  std::lock_guard<std::mutex> lock(impl_->mu);
  auto& r = impl_->registers;
  r[kRegBoothState] = static_cast<uint16_t>(state.state);
  // Unsigned wrap-around is the intended heartbeat behaviour (protocol/modbus.md).
  r[kRegHeartbeat] = static_cast<uint16_t>(r[kRegHeartbeat] + 1u);
  r[kRegCurrentLamp] = state.current_lamp < 0 ? kNoLampRegister
                                              : static_cast<uint16_t>(state.current_lamp + 1);
  r[kRegLastError] = state.last_error_code;
  // 32-bit counters: high word at the lower address ("big-endian word order"), the order
  // most panels call ABCD.
  r[kRegJobsCompletedHi] = static_cast<uint16_t>(state.jobs_completed >> 16);
  r[kRegJobsCompletedLo] = static_cast<uint16_t>(state.jobs_completed & 0xFFFFu);
  r[kRegJobsFailedHi] = static_cast<uint16_t>(state.jobs_failed >> 16);
  r[kRegJobsFailedLo] = static_cast<uint16_t>(state.jobs_failed & 0xFFFFu);
  r[kRegJobsQueued] = state.jobs_queued;
  return OkStatus();
}

std::vector<PanelCommand> ModbusPanel::PollCommands() {
  std::lock_guard<std::mutex> lock(impl_->mu);
  std::vector<PanelCommand> out;
  out.swap(impl_->commands);
  return out;
}

#if IMPASTO_WITH_MODBUS

bool ModbusPanel::Built() { return true; }

Status ModbusPanel::Start(const std::string& address, int port) {
  if (impl_->thread.joinable()) {
    return MakeError(ErrorCode::kInvalidArgument, "the panel server is already running",
                     Where(address, impl_->bound_port.load()));
  }
  if (port < 0 || port > 65535) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "port " + std::to_string(port) + " is outside 0..65535", Where(address, port));
  }
  // libmodbus passes the address to inet_addr(), which maps garbage to 255.255.255.255; check
  // it here so the error says what is wrong.
  in_addr parsed{};
  if (inet_pton(AF_INET, address.c_str(), &parsed) != 1) {
    return MakeError(ErrorCode::kInvalidArgument,
                     "'" + address + "' is not a dotted IPv4 address", Where(address, port));
  }
  impl_->ctx = modbus_new_tcp(address.c_str(), port);
  if (impl_->ctx == nullptr) {
    return MakeError(ErrorCode::kIo, std::string("cannot create the Modbus context: ") +
                                         modbus_strerror(errno), Where(address, port));
  }
  // A request already begun must arrive within 200 ms, or the connection is dropped; bounds
  // how long one stalled panel can delay the others (default is 500 ms).
  modbus_set_byte_timeout(impl_->ctx, 0, 200000);
  impl_->listen_fd = modbus_tcp_listen(impl_->ctx, 8);
  if (impl_->listen_fd < 0) {
    const int err = errno;
    impl_->Release();
    return MakeError(ErrorCode::kIo,
                     std::string("cannot listen (port in use, or address not local?): ") +
                         modbus_strerror(err), Where(address, port));
  }
  sockaddr_in bound{};
  socklen_t len = sizeof(bound);
  if (getsockname(impl_->listen_fd, reinterpret_cast<sockaddr*>(&bound), &len) != 0) {
    const int err = errno;
    impl_->Release();
    return MakeError(ErrorCode::kIo, std::string("getsockname failed: ") + modbus_strerror(err),
                     Where(address, port));
  }
  impl_->mapping = modbus_mapping_new(kCoilCount, 0, kRegisterCount, kRegisterCount);
  if (impl_->mapping == nullptr) {
    impl_->Release();
    return MakeError(ErrorCode::kInternal, "cannot allocate the Modbus register map",
                     Where(address, port));
  }
  if (pipe2(impl_->wake_fds, O_CLOEXEC | O_NONBLOCK) != 0) {
    const int err = errno;
    impl_->Release();
    return MakeError(ErrorCode::kIo, std::string("cannot create the wake-up pipe: ") +
                                         modbus_strerror(err), Where(address, port));
  }
  impl_->bound_port = ntohs(bound.sin_port);
  impl_->stop = false;
  impl_->thread = std::thread([impl = impl_.get()] { impl->Serve(); });
  return OkStatus();
}

void ModbusPanel::Stop() {
  if (!impl_->thread.joinable()) return;
  impl_->stop = true;
  const uint8_t byte = 1;
  // A full pipe already holds a wake-up, so a failed write needs no handling.
  [[maybe_unused]] const ssize_t written = write(impl_->wake_fds[1], &byte, 1);
  impl_->thread.join();
  impl_->Release();
  impl_->bound_port = 0;
}

void ModbusPanel::Impl::Release() {
  if (listen_fd >= 0) close(listen_fd);
  listen_fd = -1;
  for (int& fd : wake_fds) {
    if (fd >= 0) close(fd);
    fd = -1;
  }
  if (mapping != nullptr) modbus_mapping_free(mapping);
  mapping = nullptr;
  if (ctx != nullptr) {
    // The context's socket is whichever client was served last; Serve() closed it already.
    modbus_set_socket(ctx, -1);
    modbus_free(ctx);
  }
  ctx = nullptr;
}

void ModbusPanel::Impl::Serve() {
  constexpr size_t kMaxClients = 16;   // more panels than a booth has; bounds the fd set
  // Stop() also wakes select() through the pipe; the interval is only a safety net.
  constexpr long kPollInterval_us = 50000;
  std::vector<int> clients;
  while (!stop.load()) {
    fd_set readable;
    FD_ZERO(&readable);
    FD_SET(listen_fd, &readable);
    FD_SET(wake_fds[0], &readable);
    int max_fd = listen_fd > wake_fds[0] ? listen_fd : wake_fds[0];
    for (int fd : clients) {
      FD_SET(fd, &readable);
      if (fd > max_fd) max_fd = fd;
    }
    timeval tv{0, kPollInterval_us};
    const int n = select(max_fd + 1, &readable, nullptr, nullptr, &tv);
    if (n <= 0 || FD_ISSET(wake_fds[0], &readable)) continue;  // the loop test sees stop
    if (FD_ISSET(listen_fd, &readable)) {
      const int fd = accept(listen_fd, nullptr, nullptr);
      if (fd >= 0) {
        if (clients.size() >= kMaxClients || fd >= FD_SETSIZE) {
          close(fd);
        } else {
          // Replies are one small send each; without this, Nagle plus the panel's delayed
          // ACK can hold a reply back by ~40 ms.
          const int one = 1;
          setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
          clients.push_back(fd);
        }
      }
    }
    for (size_t i = 0; i < clients.size();) {
      const int fd = clients[i];
      if (FD_ISSET(fd, &readable) && !ServeOne(fd)) {
        close(fd);
        clients.erase(clients.begin() + static_cast<std::ptrdiff_t>(i));
      } else {
        ++i;
      }
    }
  }
  for (int fd : clients) close(fd);
}

// Answers one request on `fd`; false when the connection is gone or broken.
bool ModbusPanel::Impl::ServeOne(int fd) {
  modbus_set_socket(ctx, fd);
  std::array<uint8_t, MODBUS_TCP_MAX_ADU_LENGTH> query{};
  const int rc = modbus_receive(ctx, query.data());
  if (rc == 0) return true;  // a request libmodbus chose to ignore
  if (rc < 0) return false;  // EOF, reset, or a request that stalled past the byte timeout
  {
    std::lock_guard<std::mutex> lock(mu);
    for (int i = 0; i < kRegisterCount; ++i) {
      mapping->tab_registers[i] = registers[static_cast<size_t>(i)];
      mapping->tab_input_registers[i] = registers[static_cast<size_t>(i)];
    }
  }
  for (int i = 0; i < kCoilCount; ++i) mapping->tab_bits[i] = 0;
  if (modbus_reply(ctx, query.data(), rc, mapping) < 0) return false;
  std::lock_guard<std::mutex> lock(mu);
  if (mapping->tab_bits[kCoilStartRequest] != 0) commands.push_back(PanelCommand::kStart);
  if (mapping->tab_bits[kCoilStopRequest] != 0) commands.push_back(PanelCommand::kStop);
  return true;
}

#else  // !IMPASTO_WITH_MODBUS

bool ModbusPanel::Built() { return false; }

Status ModbusPanel::Start(const std::string& address, int port) {
  return MakeError(ErrorCode::kUnsupported,
                   "this build has no Modbus panel (configure with -DIMPASTO_WITH_MODBUS=ON)",
                   Where(address, port));
}

void ModbusPanel::Stop() {}

#endif  // IMPASTO_WITH_MODBUS

}  // namespace impasto::io
