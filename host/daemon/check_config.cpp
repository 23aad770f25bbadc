// `impastod --check-config` (check_config.h): each item stat()s, access()es or test-writes
// what the daemon would open, and says what it found in words a person installing the booth
// can act on.
#include "daemon/check_config.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <grp.h>
#include <netdb.h>
#include <netinet/in.h>
#include <pwd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "daemon/booth_gpio.h"
#include "rig/transport.h"

namespace impasto::daemon {
namespace {

namespace fs = std::filesystem;

ConfigCheck Ok(std::string item, std::string detail) {
  return {std::move(item), true, std::move(detail)};
}
ConfigCheck Fail(std::string item, std::string detail) {
  return {std::move(item), false, std::move(detail)};
}

std::string Kind(const struct stat& st) {
  if (S_ISREG(st.st_mode)) return "a regular file";
  if (S_ISDIR(st.st_mode)) return "a folder";
  if (S_ISCHR(st.st_mode)) return "a character device";
  if (S_ISBLK(st.st_mode)) return "a block device";
  if (S_ISSOCK(st.st_mode)) return "a socket";
  if (S_ISFIFO(st.st_mode)) return "a FIFO";
  return "a special file";
}

std::string UserName() {
  const uid_t uid = ::geteuid();
  const passwd* pw = ::getpwuid(uid);
  return std::string(pw != nullptr ? pw->pw_name : "uid") + " (uid " + std::to_string(uid) + ")";
}

std::string GroupName(gid_t gid) {
  const group* gr = ::getgrgid(gid);
  return gr != nullptr ? gr->gr_name : std::to_string(gid);
}

std::string Octal(mode_t mode) {
  char text[8];
  std::snprintf(text, sizeof text, "%04o", static_cast<unsigned>(mode & 07777));
  return text;
}

// " -> /dev/ttyACM0" for a path that is (or passes through) a symlink, else "".
std::string ResolvedSuffix(const std::string& path) {
  std::error_code ec;
  const fs::path real = fs::canonical(path, ec);
  return ec || real == fs::path(path) ? "" : " -> " + real.string();
}

// A device node the daemon opens read-write (serial port, V4L2 node).
ConfigCheck CheckDevice(const std::string& item, const std::string& what, const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int err = errno;
    if (err == ENOENT) {
      return Fail(item, what + " " + path + ": no such device (plugged in? the right name?)");
    }
    return Fail(item, what + " " + path + ": " + std::strerror(err));
  }
  if (!S_ISCHR(st.st_mode)) {
    return Fail(item, what + " " + path + " is " + Kind(st) + ", not a character device");
  }
  const std::string group = GroupName(st.st_gid);
  if (::access(path.c_str(), R_OK | W_OK) != 0) {
    return Fail(item, what + " " + path + " (group " + group + ", mode " + Octal(st.st_mode) +
                          ") cannot be opened read-write by " + UserName() +
                          ": add the user to group " + group);
  }
  return Ok(item, what + " " + path + ResolvedSuffix(path) + " (character device " +
                      std::to_string(major(st.st_rdev)) + ":" + std::to_string(minor(st.st_rdev)) +
                      ", group " + group + ", not opened)");
}

ConfigCheck CheckRig(const std::string& text) {
  const std::string item = "rig";
  auto spec = rig::ParsePort(text);
  if (!spec.ok()) return Fail(item, spec.error().ToString());
  switch (spec->kind) {
    case rig::PortKind::kSerial:
      return CheckDevice(item, "serial device", spec->path);
    case rig::PortKind::kUnix: {
      const std::string& path = spec->path;
      struct stat st {};
      if (::stat(path.c_str(), &st) != 0) {
        const int err = errno;
        if (err == ENOENT) {
          return Fail(item,
                      "unix socket " + path +
                          ": no such socket (is the lamp controller or impasto-fw-sim running?)");
        }
        return Fail(item, "unix socket " + path + ": " + std::strerror(err));
      }
      if (!S_ISSOCK(st.st_mode)) {
        return Fail(item, "unix socket " + path + " is " + Kind(st) + ", not a socket");
      }
      // connect(2) on a unix socket needs write permission on it.
      if (::access(path.c_str(), W_OK) != 0) {
        return Fail(item, "unix socket " + path + " (group " + GroupName(st.st_gid) + ", mode " +
                              Octal(st.st_mode) + ") is not writable by " + UserName());
      }
      return Ok(item, "unix socket " + path + " (not connected)");
    }
    case rig::PortKind::kTcp: {
      addrinfo hints{};
      hints.ai_socktype = SOCK_STREAM;
      hints.ai_flags = AI_NUMERICSERV;
      addrinfo* found = nullptr;
      const std::string port = std::to_string(spec->tcp_port);
      const int rc = ::getaddrinfo(spec->host.c_str(), port.c_str(), &hints, &found);
      if (rc != 0) {
        return Fail(item, "tcp " + spec->host + ":" + port + ": cannot resolve " + spec->host +
                              ": " + ::gai_strerror(rc));
      }
      char address[NI_MAXHOST] = "?";
      ::getnameinfo(found->ai_addr, found->ai_addrlen, address, sizeof address, nullptr, 0,
                    NI_NUMERICHOST);
      ::freeaddrinfo(found);
      return Ok(item, "tcp " + spec->host + ":" + port + " (" + address + ", not connected)");
    }
  }
  return Fail(item, "unknown port kind");
}

ConfigCheck CheckCamera(const std::string& spec) {
  const std::string item = "camera";
  const auto colon = spec.find(':');
  const std::string kind = spec.substr(0, colon);
  const std::string arg = colon == std::string::npos ? "" : spec.substr(colon + 1);
  if (kind == "v4l2") return CheckDevice(item, "v4l2 device", arg);
  if (kind == "libcamera") {
    return Ok(item, "libcamera camera \"" + arg +
                        "\" (not opened: the id is looked up when a job starts)");
  }
  if (kind != "sim") return Fail(item, "\"" + spec + "\" is not sim:, v4l2: or libcamera:");
  // The layouts imaging::ReadStack reads.
  std::error_code ec;
  const fs::path dir(arg);
  if (fs::is_regular_file(dir, ec) && dir.extension() == ".json") {
    return Ok(item, "sim: replays the stack of manifest " + arg);
  }
  if (!fs::exists(dir, ec)) return Fail(item, "sim stack " + arg + ": no such folder");
  if (!fs::is_directory(dir, ec)) return Fail(item, "sim stack " + arg + " is not a folder");
  if (fs::exists(dir / "manifest.json", ec)) {
    return Ok(item, "sim: replays the stack in " + arg + " (manifest.json)");
  }
  if (fs::exists(dir / "light_directions.txt", ec)) {
    return Ok(item, "sim: replays the DiLiGenT folder " + arg);
  }
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.path().extension() == ".lp") {
      return Ok(item, "sim: replays the RTI stack " + e.path().string());
    }
  }
  return Fail(
      item, "sim stack " + arg + " has no manifest.json (nor light_directions.txt or a .lp file)");
}

ConfigCheck CheckCalibration(const fs::path& root) {
  const std::string item = "calibration";
  std::error_code ec;
  if (!fs::exists(root, ec)) {
    return Fail(
        item, root.string() + ": no such folder (write a bundle with `impasto calibrate bundle`)");
  }
  if (!fs::is_directory(root, ec)) return Fail(item, root.string() + " is not a folder");
  if (fs::exists(root / "bundle.json", ec)) {
    return Ok(item, "version folder " + root.string() +
                        " (every job uses this version, not a root's current)");
  }
  const fs::path current = root / "current";
  if (!fs::exists(fs::symlink_status(current, ec))) {
    return Fail(item,
                root.string() +
                    " has neither bundle.json nor current: not a bundle root or version folder");
  }
  const std::string target =
      fs::is_symlink(current, ec) ? fs::read_symlink(current, ec).string() : "(not a link)";
  if (!fs::exists(current / "bundle.json", ec)) {
    return Fail(item,
                "bundle root " + root.string() + ": current -> " + target + " has no bundle.json");
  }
  if (::access((current / "bundle.json").c_str(), R_OK) != 0) {
    return Fail(item, "bundle root " + root.string() + ": current/bundle.json is not readable by " +
                          UserName());
  }
  return Ok(item, "bundle root " + root.string() + ", current -> " + target);
}

// Creates and removes a file in `dir`: the one test of writability that also catches
// read-only mounts, ACLs and full inode tables.  0 or the errno.
int TryWrite(const fs::path& dir) {
  const fs::path probe = dir / (".impastod-check-" + std::to_string(::getpid()));
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) return errno;
  ::close(fd);
  return ::unlink(probe.c_str()) == 0 ? 0 : errno;
}

std::string FreeSpace(const fs::path& dir) {
  std::error_code ec;
  const fs::space_info space = fs::space(dir, ec);
  if (ec) return "free space unknown: " + ec.message();
  return std::to_string(space.available / 1000000) + " MB free";
}

// A folder the daemon writes to: it exists and is writable, or its nearest existing parent is
// (the daemon creates it).  `subfolders` and `files` that already exist must be writable too:
// a spool once run by root keeps root-owned folders a service user cannot rename into.
ConfigCheck CheckFolder(const std::string& item, const fs::path& configured,
                        const std::vector<std::string>& subfolders,
                        const std::vector<std::string>& files) {
  std::error_code ec;
  const fs::path path = fs::absolute(configured, ec);
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (!S_ISDIR(st.st_mode)) {
      return Fail(item, path.string() + " is " + Kind(st) + ", not a folder");
    }
    if (const int err = TryWrite(path); err != 0) {
      return Fail(item, path.string() + " (owner " + std::to_string(st.st_uid) + ", mode " +
                            Octal(st.st_mode) + ") is not writable by " + UserName() + ": " +
                            std::strerror(err));
    }
    for (const std::string& sub : subfolders) {
      struct stat sst {};
      if (::stat((path / sub).c_str(), &sst) != 0) continue;  // created at start
      if (!S_ISDIR(sst.st_mode)) {
        return Fail(item, (path / sub).string() + " is " + Kind(sst) + ", not a folder");
      }
      if (const int err = TryWrite(path / sub); err != 0) {
        return Fail(item, (path / sub).string() + " is not writable by " + UserName() + ": " +
                              std::strerror(err));
      }
    }
    for (const std::string& file : files) {
      if (fs::exists(path / file, ec) && ::access((path / file).c_str(), W_OK) != 0) {
        return Fail(item, (path / file).string() + " is not writable by " + UserName());
      }
    }
    return Ok(item, path.string() + " (writable, " + FreeSpace(path) + ")");
  }
  if (errno != ENOENT) return Fail(item, path.string() + ": " + std::strerror(errno));
  fs::path parent = path.parent_path();
  while (!parent.empty() && !fs::exists(parent, ec) && parent != parent.root_path()) {
    parent = parent.parent_path();
  }
  if (!fs::is_directory(parent, ec)) {
    return Fail(item,
                path.string() + " does not exist and " + parent.string() + " is not a folder");
  }
  if (const int err = TryWrite(parent); err != 0) {
    return Fail(item, path.string() + " does not exist and cannot be created: " + parent.string() +
                          " is not writable by " + UserName() + ": " + std::strerror(err));
  }
  return Ok(item, path.string() + " does not exist yet; impastod will create it in " +
                      parent.string() + " (writable, " + FreeSpace(parent) + ")");
}

ConfigCheck CheckModbus(const std::string& address, int port) {
  const std::string item = "modbus";
  if (port == 0) return Ok(item, "no panel (modbus.port is 0)");
  const std::string where = address + ":" + std::to_string(port);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(static_cast<uint16_t>(port));
  if (::inet_pton(AF_INET, address.c_str(), &sa.sin_addr) != 1) {
    return Fail(item, "\"" + address + "\" is not a dotted IPv4 address");
  }
  // Bound as libmodbus's modbus_tcp_listen() binds (SO_REUSEADDR), then closed at once.
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Fail(item, where + ": socket: " + std::strerror(errno));
  const int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  const int rc = ::bind(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof sa);
  const int err = errno;
  ::close(fd);
  if (rc == 0) return Ok(item, "the panel would listen on " + where);
  switch (err) {
    case EADDRINUSE:
      return Fail(item, where + " is in use (by the running impastod? then this is expected)");
    case EACCES:
      return Fail(item, "port " + std::to_string(port) + " is below 1024: " + UserName() +
                            " needs CAP_NET_BIND_SERVICE (AmbientCapabilities= in the unit)");
    case EADDRNOTAVAIL:
      return Fail(item, address + " is not an address of this host");
    default:
      return Fail(item, where + ": " + std::strerror(err));
  }
}

// The booth's own lines (door, light, trigger), opened as the daemon opens them and released
// at once; the outputs are driven inactive meanwhile, which is what the daemon does at start.
ConfigCheck CheckGpio(const std::optional<GpioConfig>& gpio) {
  const std::string item = "gpio";
  if (!gpio) return Ok(item, "no gpio section: no door switch, status light or trigger on the host");
  auto describe = [&](const char* role, const std::optional<GpioLine>& l) -> std::string {
    if (!l) return "";
    const std::string chip = l->chip.empty() ? gpio->chip : l->chip;
    return std::string(role) + " " + chip + " line " + std::to_string(l->line) +
           (l->active_low ? " (active low)" : "") + "; ";
  };
  const std::string lines = describe("door", gpio->door) + describe("light", gpio->light) +
                            describe("trigger", gpio->trigger);
  auto opened = BoothGpio::Open(*gpio);
  if (!opened.ok()) {
    return Fail(item, opened.error().ToString() +
                          " (in use by the running impastod? then this is expected)");
  }
  return Ok(item, lines.empty() ? "a gpio section with no lines" : "opened " + lines.substr(0, lines.size() - 2));
}

ConfigCheck CheckUser() {
  std::vector<gid_t> groups{::getegid()};
  std::vector<gid_t> extra(static_cast<size_t>(std::max(0, ::getgroups(0, nullptr))));
  extra.resize(
      static_cast<size_t>(std::max(0, ::getgroups(static_cast<int>(extra.size()), extra.data()))));
  for (gid_t g : extra) {
    if (std::find(groups.begin(), groups.end(), g) == groups.end()) groups.push_back(g);
  }
  std::string detail = "checked as " + UserName() + ", groups";
  for (gid_t g : groups) detail += " " + GroupName(g);
  if (::geteuid() == 0) {
    detail += " (root passes every permission check: run this as the service's user)";
  }
  return Ok("user", detail);
}

// The spool's folders (spool.h) and any other folder already in it: the daemon renames job
// files between them, so each must be writable.
std::vector<std::string> SpoolSubfolders(const fs::path& spool) {
  std::vector<std::string> subs = {"incoming", "running",     "done",
                                   "failed",   "interrupted", "requests"};
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(spool, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_directory(ec) && std::find(subs.begin(), subs.end(), name) == subs.end()) {
      subs.push_back(name);
    }
  }
  return subs;
}

}  // namespace

std::vector<ConfigCheck> CheckConfig(const DaemonConfig& config) {
  std::vector<ConfigCheck> out;
  if (!config.source.empty()) out.push_back(Ok("config", config.source.string() + " (parsed)"));
  out.push_back(CheckUser());
  out.push_back(CheckRig(config.rig));
  out.push_back(CheckCamera(config.camera));
  out.push_back(CheckCalibration(config.calibration));
  out.push_back(
      CheckFolder("spool", config.spool, SpoolSubfolders(config.spool), {"journal.jsonl"}));
  out.push_back(CheckFolder("output", config.output, {}, {"dose.jsonl"}));
  out.push_back(CheckModbus(config.modbus_address, config.modbus_port));
  out.push_back(CheckGpio(config.gpio));
  return out;
}

std::string FormatCheck(const ConfigCheck& check) {
  return std::string(check.ok ? "ok" : "FAIL") + " " + check.item + ": " + check.detail;
}

bool AllOk(const std::vector<ConfigCheck>& checks) {
  for (const ConfigCheck& c : checks) {
    if (!c.ok) return false;
  }
  return true;
}

}  // namespace impasto::daemon
