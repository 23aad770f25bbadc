// `impastod --check-config`: each item is ok for a setup that works and fails, saying why,
// for a missing calibration, an unwritable output, a rig socket path that is a plain file, a
// taken panel port, and the other mistakes an installation makes.
#include "daemon/check_config.h"

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>

namespace impasto::daemon {
namespace {
namespace fs = std::filesystem;

// A unix socket bound (not listening is enough for stat) for the life of the object.
class BoundUnixSocket {
 public:
  explicit BoundUnixSocket(const fs::path& path) {
    fd_ = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un sa{};
    sa.sun_family = AF_UNIX;
    std::strncpy(sa.sun_path, path.c_str(), sizeof sa.sun_path - 1);
    ok_ = fd_ >= 0 && ::bind(fd_, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) == 0;
  }
  ~BoundUnixSocket() {
    if (fd_ >= 0) ::close(fd_);
  }
  bool ok() const { return ok_; }

 private:
  int fd_ = -1;
  bool ok_ = false;
};

class CheckConfigTest : public ::testing::Test {
 protected:
  void SetUp() override {
    // Short: a unix socket path must fit sun_path (108 bytes).
    dir_ = fs::temp_directory_path() /
           ("impcc_" + std::to_string(::getpid()) + "_" + std::to_string(++counter_));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "stack");
    std::ofstream(dir_ / "stack" / "manifest.json") << "{}";
    fs::create_directories(dir_ / "calib" / "v1");
    std::ofstream(dir_ / "calib" / "v1" / "bundle.json") << "{}";
    fs::create_directory_symlink("v1", dir_ / "calib" / "current");
    fs::create_directories(dir_ / "out");
    socket_ = std::make_unique<BoundUnixSocket>(dir_ / "rig.sock");
    ASSERT_TRUE(socket_->ok()) << std::strerror(errno);

    config_.rig = "unix:" + (dir_ / "rig.sock").string();
    config_.camera = "sim:" + (dir_ / "stack").string();
    config_.calibration = dir_ / "calib";
    config_.spool = dir_ / "spool";  // absent: impastod creates it
    config_.output = dir_ / "out";
    config_.modbus_port = 0;
  }
  void TearDown() override {
    socket_.reset();
    std::error_code ec;
    fs::permissions(dir_ / "out", fs::perms::owner_all, ec);
    fs::remove_all(dir_, ec);
  }
  ConfigCheck Item(const std::string& name) const {
    for (const ConfigCheck& c : CheckConfig(config_)) {
      if (c.item == name) return c;
    }
    ADD_FAILURE() << "no item " << name;
    return {};
  }
  static std::string Report(const std::vector<ConfigCheck>& checks) {
    std::string text;
    for (const ConfigCheck& c : checks) text += FormatCheck(c) + "\n";
    return text;
  }

  static inline int counter_ = 0;
  fs::path dir_;
  std::unique_ptr<BoundUnixSocket> socket_;
  DaemonConfig config_;
};

TEST_F(CheckConfigTest, AWorkingSetupIsOkInEveryItem) {
  config_.source = dir_ / "booth.json";
  const auto checks = CheckConfig(config_);
  EXPECT_TRUE(AllOk(checks)) << Report(checks);
  std::vector<std::string> items;
  for (const ConfigCheck& c : checks) items.push_back(c.item);
  EXPECT_EQ(items, (std::vector<std::string>{"config", "user", "rig", "camera", "calibration",
                                             "spool", "output", "modbus", "gpio"}));
  EXPECT_NE(Item("calibration").detail.find("current -> v1"), std::string::npos);
  EXPECT_NE(Item("spool").detail.find("will create it in " + dir_.string()), std::string::npos);
  EXPECT_NE(Item("output").detail.find("MB free"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir_ / "spool"));  // a check creates nothing
  EXPECT_TRUE(fs::is_empty(dir_ / "out"));   // and leaves no probe file behind
}

// The booth's host-side lines are opened as the daemon would open them: a door line that is
// not there fails naming its role and line; one that is there is listed.
TEST_F(CheckConfigTest, GpioLinesAreOpenedAndAMissingOneFailsNamingIt) {
  fs::create_directories(dir_ / "lines");
  GpioConfig g;
  g.chip = "fake:" + (dir_ / "lines").string();
  g.door = GpioLine{g.chip, 17, true};
  config_.gpio = g;
  const ConfigCheck missing = Item("gpio");
  EXPECT_FALSE(missing.ok);
  EXPECT_NE(missing.detail.find("gpio.door"), std::string::npos) << missing.detail;
  std::ofstream(dir_ / "lines" / "17") << "1\n";
  const ConfigCheck present = Item("gpio");
  EXPECT_TRUE(present.ok) << present.detail;
  EXPECT_NE(present.detail.find("door " + g.chip + " line 17 (active low)"), std::string::npos)
      << present.detail;
}

TEST_F(CheckConfigTest, MissingCalibrationFailsNamingThePath) {
  config_.calibration = dir_ / "no_calib";
  const auto checks = CheckConfig(config_);
  EXPECT_FALSE(AllOk(checks));
  const ConfigCheck c = Item("calibration");
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.detail.find((dir_ / "no_calib").string() + ": no such folder"), std::string::npos)
      << c.detail;
  for (const ConfigCheck& other : checks) {
    if (other.item != "calibration") {
      EXPECT_TRUE(other.ok) << FormatCheck(other);
    }
  }
}

TEST_F(CheckConfigTest, CalibrationRootWithoutUsableCurrentFails) {
  fs::remove(dir_ / "calib" / "current");
  EXPECT_NE(Item("calibration").detail.find("neither bundle.json nor current"), std::string::npos);
  fs::create_directory_symlink("v2", dir_ / "calib" / "current");  // dangling
  const ConfigCheck c = Item("calibration");
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.detail.find("current -> v2 has no bundle.json"), std::string::npos) << c.detail;
  config_.calibration = dir_ / "calib" / "v1";  // a version folder is fine
  EXPECT_TRUE(Item("calibration").ok);
}

TEST_F(CheckConfigTest, UnwritableOutputOrSpoolFolderFails) {
  fs::permissions(dir_ / "out", fs::perms::owner_read | fs::perms::owner_exec);  // 0500
  // Root (or CAP_DAC_OVERRIDE) writes through the mode bits, so the check would rightly pass.
  if (std::ofstream(dir_ / "out" / "probe")) {
    fs::remove(dir_ / "out" / "probe");
    GTEST_SKIP() << "this process writes into a 0500 folder (root or CAP_DAC_OVERRIDE): "
                    "run the test as an ordinary user to exercise the unwritable case";
  }
  const ConfigCheck c = Item("output");
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.detail.find("mode 0500) is not writable by"), std::string::npos) << c.detail;
  config_.output = dir_ / "out" / "sub";  // absent, under the unwritable folder
  EXPECT_NE(Item("output").detail.find("cannot be created"), std::string::npos);
  // A spool folder left by a run as another user: the daemon could not rename into it.
  fs::create_directories(dir_ / "spool" / "done");
  fs::permissions(dir_ / "spool" / "done", fs::perms::owner_read | fs::perms::owner_exec);
  const ConfigCheck spool = Item("spool");
  EXPECT_FALSE(spool.ok);
  EXPECT_NE(spool.detail.find("done is not writable by"), std::string::npos) << spool.detail;
  fs::permissions(dir_ / "spool" / "done", fs::perms::owner_all);
}

TEST_F(CheckConfigTest, FolderThatIsAFileOrHoldsAFileForASubfolderFails) {
  std::ofstream(dir_ / "spool") << "";
  EXPECT_NE(Item("spool").detail.find("is a regular file, not a folder"), std::string::npos);
  fs::remove(dir_ / "spool");
  fs::create_directories(dir_ / "spool");
  std::ofstream(dir_ / "spool" / "running") << "";
  const ConfigCheck c = Item("spool");
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.detail.find("running is a regular file"), std::string::npos) << c.detail;
}

TEST_F(CheckConfigTest, RigUnixPathThatIsARegularFileFails) {
  std::ofstream(dir_ / "rig.txt") << "not a socket";
  config_.rig = "unix:" + (dir_ / "rig.txt").string();
  const ConfigCheck c = Item("rig");
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.detail.find("is a regular file, not a socket"), std::string::npos) << c.detail;
  config_.rig = "unix:" + (dir_ / "absent.sock").string();
  EXPECT_NE(Item("rig").detail.find("no such socket"), std::string::npos);
}

TEST_F(CheckConfigTest, RigSerialDeviceMustBeACharacterDevice) {
  config_.rig = "/dev/null";  // a character device every user may open read-write
  EXPECT_TRUE(Item("rig").ok) << Item("rig").detail;
  config_.rig = (dir_ / "stack" / "manifest.json").string();
  EXPECT_NE(Item("rig").detail.find("is a regular file, not a character device"),
            std::string::npos);
  config_.rig = "/dev/impasto_no_such_tty";
  EXPECT_NE(Item("rig").detail.find("no such device"), std::string::npos);
}

TEST_F(CheckConfigTest, RigTcpAddressParsesOrIsRefusedWithTheParsersMessage) {
  config_.rig = "tcp:127.0.0.1:5555";
  EXPECT_TRUE(Item("rig").ok) << Item("rig").detail;
  config_.rig = "tcp:127.0.0.1:0";
  const ConfigCheck c = Item("rig");
  EXPECT_FALSE(c.ok);
  EXPECT_NE(c.detail.find("TCP port must be 1-65535"), std::string::npos) << c.detail;
}

TEST_F(CheckConfigTest, CameraStackWithoutManifestAndV4l2NodeThatIsNoDeviceFail) {
  fs::remove(dir_ / "stack" / "manifest.json");
  EXPECT_NE(Item("camera").detail.find("has no manifest.json"), std::string::npos);
  config_.camera = "v4l2:" + (dir_ / "stack").string();
  EXPECT_NE(Item("camera").detail.find("is a folder, not a character device"), std::string::npos);
  config_.camera = "v4l2:/dev/null";
  EXPECT_TRUE(Item("camera").ok);
  config_.camera = "libcamera:/base/soc/i2c0mux/i2c@1/imx477@1a";
  EXPECT_TRUE(Item("camera").ok);
}

TEST_F(CheckConfigTest, PanelPortInUseOrAddressNotIpv4Fails) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof sa;
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa), 0);
  ASSERT_EQ(::listen(fd, 1), 0);
  ASSERT_EQ(::getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &len), 0);
  config_.modbus_address = "127.0.0.1";
  config_.modbus_port = ntohs(sa.sin_port);
  const ConfigCheck taken = Item("modbus");
  EXPECT_FALSE(taken.ok);
  EXPECT_NE(taken.detail.find("is in use"), std::string::npos) << taken.detail;
  ::close(fd);
  EXPECT_TRUE(Item("modbus").ok) << Item("modbus").detail;  // free again
  config_.modbus_address = "localhost";
  EXPECT_NE(Item("modbus").detail.find("not a dotted IPv4 address"), std::string::npos);
}

TEST(CheckConfigFormat, OneLinePerItemStartingOkOrFail) {
  EXPECT_EQ(FormatCheck({"rig", true, "unix socket /run/x.sock"}),
            "ok rig: unix socket /run/x.sock");
  EXPECT_EQ(FormatCheck({"output", false, "/srv/out is not writable"}),
            "FAIL output: /srv/out is not writable");
  EXPECT_TRUE(AllOk({}));
  EXPECT_FALSE(AllOk({{"a", true, ""}, {"b", false, ""}}));
}

}  // namespace
}  // namespace impasto::daemon
