// BoothTest set-up: simulated painting, bundle, camera stack, controller, daemon.
#include "daemon_fixture.h"

#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

#include <modbus/modbus.h>

#include "calib/bundle.h"
#include "calib/lights.h"
#include "calib/linearity.h"
#include "calib/white.h"
#include "imaging/stack_io.h"
#include "imaging/image_io.h"
#include "render/exports.h"

namespace impasto::daemon_test {
namespace fs = std::filesystem;
using std::chrono::milliseconds;

PanelClient::~PanelClient() {
  if (ctx_) {
    modbus_close(static_cast<modbus_t*>(ctx_));
    modbus_free(static_cast<modbus_t*>(ctx_));
  }
}

bool PanelClient::Connect(int port, milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    modbus_t* m = modbus_new_tcp("127.0.0.1", port);
    if (m && modbus_connect(m) == 0) {
      modbus_set_response_timeout(m, 1, 0);
      ctx_ = m;
      return true;
    }
    if (m) modbus_free(m);
    std::this_thread::sleep_for(milliseconds(20));
  }
  return false;
}

bool PanelClient::Read(std::array<uint16_t, 10>* regs) {
  return ctx_ && modbus_read_input_registers(static_cast<modbus_t*>(ctx_), 0, 10, regs->data()) == 10;
}

bool PanelClient::WriteCoil(int address) {
  return ctx_ && modbus_write_bit(static_cast<modbus_t*>(ctx_), address, 1) == 1;
}

namespace {

imaging::ImageF ToFloat(const imaging::ImageU16& im) {
  imaging::ImageF f(im.width(), im.height(), im.channels());
  for (size_t i = 0; i < im.sample_count(); ++i) f.data()[i] = im.data()[i];
  return f;
}

int FreeTcpPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  int port = 0;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0) {
    port = ntohs(a.sin_port);
  }
  close(fd);
  return port;
}

// The bundle the booth would have after calibration, made from the simulator's own lamps,
// white boards (dark-subtracted, as calibrate white writes them) and dark frame.
std::string MakeBundle(const imaging::Stack& st, const fs::path& work, const fs::path& root) {
  calib::LightCalibration lights;
  lights.camera = {st.width(), st.height(), st.pixel_pitch_mm, st.camera_distance_mm};
  lights.sphere_diameter_mm = 25.4;
  calib::WhiteCalibration white;
  const imaging::ImageF dark = ToFloat(*st.dark);
  for (size_t i = 0; i < st.frames.size(); ++i) {
    calib::LampCalibration l;
    l.name = st.frames[i].lamp.name;
    l.direction = st.frames[i].lamp.direction;
    l.position_mm = st.frames[i].lamp.position_mm;
    lights.lamps.push_back(l);
    calib::LampWhite w;
    w.lamp = l.name;
    w.mean = ToFloat(st.white[i]);
    for (size_t k = 0; k < w.mean.sample_count(); ++k) w.mean.data()[k] -= dark.data()[k];
    w.stddev = imaging::ImageF(st.width(), st.height(), 3, 0.0f);
    w.frames = 1;
    white.lamps.push_back(std::move(w));
  }
  white.dark = dark;
  white.dark_stddev = imaging::ImageF(st.width(), st.height(), 3, 0.0f);
  calib::LinearityResult lin;
  lin.white_level = st.white_level;
  lin.black_level = st.black_level;
  if (!calib::WriteLightsJson(lights, work / "lights.json").ok() ||
      !calib::WriteWhiteCalibration(white, work / "white").ok() ||
      !calib::WriteLinearityJson(lin, work / "linearity.json").ok()) {
    return "";
  }
  calib::BundleInputs in;
  in.lights_json = work / "lights.json";
  in.white_dir = work / "white";
  in.linearity_json = work / "linearity.json";
  in.camera = (fs::path(st.source) / "camera.csv").string();
  in.illuminant = (fs::path(st.source) / "illuminant.csv").string();
  for (const auto& l : lights.lamps) in.lux[l.name] = l.name == "TOP" ? 1000.0 : 800.0;
  in.white_reflectance = st.white_reflectance;
  auto w = calib::WriteBundle(in, root);
  if (!w.ok()) ADD_FAILURE() << w.error().ToString();
  return w.ok() ? w->version_id : "";
}

}  // namespace

void BoothTest::SetUp() {
  std::string tmpl = (fs::temp_directory_path() / "impasto_daemon_XXXXXX").string();
  ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
  dir_ = tmpl;
  stack_dir_ = dir_ / "stack";
  camera_dir_ = dir_ / "camera";
  bundle_root_ = dir_ / "bundles";
  spool_ = dir_ / "spool";
  out_ = dir_ / "out";
  link_ = (dir_ / "fw.sock").string();
  control_ = (dir_ / "fw-control.sock").string();
  const std::string cmd = std::string("'") + IMPASTO_CLI + "' simulate --out '" + stack_dir_.string() +
                          "' --size " + sim_size_ + " --seed 1 > '" + (dir_ / "simulate.log").string() + "' 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  auto st = imaging::ReadStack(stack_dir_);
  ASSERT_TRUE(st.ok()) << st.error().ToString();
  ASSERT_EQ(st->frames.size(), 9u);
  ASSERT_TRUE(st->dark.has_value());
  st->source = stack_dir_.string();
  version_id_ = MakeBundle(*st, dir_, bundle_root_);
  ASSERT_FALSE(version_id_.empty());
  // What the camera sees: the closed-loop simulated camera returns lamp k's frame while the
  // controller has lamp k lit, the dark frame while nothing is lit (capture.h), so a frame
  // taken under the wrong lamp, or in the dark, shows.
  imaging::Stack cam = *st;
  cam.white.clear();
  const Status w = imaging::WriteStack(cam, camera_dir_);
  ASSERT_TRUE(w.ok()) << w.error().ToString();
  ASSERT_TRUE(StartSim());
}

void BoothTest::TearDown() {
  daemon_.Signal(SIGTERM);
  if (daemon_.Wait(milliseconds(5000)) < 0) daemon_.Kill();
  sim_.Kill();
  if (HasFailure()) {
    std::fprintf(stderr, "--- impastod log ---\n%s\n", DaemonLog().c_str());
    std::ifstream j(spool_ / "journal.jsonl");
    std::stringstream ss;
    ss << j.rdbuf();
    std::fprintf(stderr, "--- journal ---\n%s\n", ss.str().c_str());
  }
  std::error_code ec;
  fs::remove_all(dir_, ec);
}

bool BoothTest::StartSim() {
  std::error_code ec;
  fs::remove(control_, ec);
  if (!sim_.Start({IMPASTO_FW_SIM, "--link", "unix:" + link_, "--control", control_}, dir_ / "sim.log")) {
    return false;
  }
  const auto end = std::chrono::steady_clock::now() + milliseconds(3000);
  while (std::chrono::steady_clock::now() < end) {
    if (fs::exists(control_) && fs::exists(link_)) return true;
    std::this_thread::sleep_for(milliseconds(10));
  }
  return false;
}

double MeanNormalErrorDeg(const archive::Archive& a, const fs::path& truth_exr) {
  auto truth = imaging::ReadImageF(truth_exr);
  EXPECT_TRUE(truth.ok()) << truth_exr;
  if (!truth.ok()) return 180.0;
  const imaging::ImageF n = render::NormalsImage(a);
  double sum = 0.0;
  int count = 0;
  for (int y = 0; y < n.height(); ++y) {
    for (int x = 0; x < n.width(); ++x) {
      if (a.confidence.at(x, y, 0) <= 0.0f) continue;
      double dot = 0.0, tn = 0.0;
      for (int c = 0; c < 3; ++c) {
        dot += n.at(x, y, c) * truth->at(x, y, c);
        tn += truth->at(x, y, c) * truth->at(x, y, c);
      }
      sum += std::acos(std::clamp(dot / std::sqrt(tn), -1.0, 1.0)) * 180.0 / M_PI;
      ++count;
    }
  }
  return count ? sum / count : 180.0;
}

bool BoothTest::StartDaemon(const nlohmann::json& overrides) {
  panel_port_ = FreeTcpPort();
  nlohmann::json c = {{"rig", "unix:" + link_}, {"camera", "sim:camera?control=" + control_},
                      {"calibration", "bundles"},
                      {"spool", "spool"}, {"output", "out"},
                      {"modbus", {{"address", "127.0.0.1"}, {"port", panel_port_}}},
                      {"lamps", {{"default", {{"settle_ms", 60}, {"exposure_ms", 30}}}}},
                      {"heartbeat_ms", 100}, {"poll_ms", 20}, {"rig_max_attempts", 3},
                      {"estimator_threads", 2}};
  c.update(overrides);
  std::ofstream(dir_ / "impastod.json") << c.dump(2);
  if (!daemon_.Start({IMPASTOD, "--config", (dir_ / "impastod.json").string()}, dir_ / "impastod.log")) {
    return false;
  }
  return panel_.Connect(panel_port_, milliseconds(5000));
}

void BoothTest::DropJob(const std::string& name, const nlohmann::json& extra,
                        const std::string& file) {
  fs::create_directories(spool_ / "incoming");
  const std::string f = file.empty() ? name + ".json" : file;
  const fs::path tmp = spool_ / "incoming" / ("." + f);
  nlohmann::json job = {{"name", name}};
  job.update(extra);
  std::ofstream(tmp) << job.dump();
  fs::rename(tmp, spool_ / "incoming" / f);
}

std::string BoothTest::SimControl(const std::string& command) {
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::snprintf(a.sun_path, sizeof a.sun_path, "%s", control_.c_str());
  std::string line;
  const std::string cmd = command + "\n";
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
      write(fd, cmd.data(), cmd.size()) == static_cast<ssize_t>(cmd.size())) {
    char ch;
    while (read(fd, &ch, 1) == 1 && ch != '\n') line += ch;
  }
  close(fd);
  return line;
}

std::vector<nlohmann::json> BoothTest::JournalEvents(const std::string& event, const std::string& job) {
  std::vector<nlohmann::json> out;
  std::ifstream in(spool_ / "journal.jsonl");
  std::string line;
  while (std::getline(in, line)) {
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded() || j.value("event", "") != event) continue;
    if (!job.empty() && j.value("job", "") != job && j.value("job_file", "") != job + ".json") continue;
    out.push_back(j);
  }
  return out;
}

bool BoothTest::WaitJournalEvent(const std::string& event, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (JournalEvents(event).empty()) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(milliseconds(10));
  }
  return true;
}

int BoothTest::Cli(const std::string& args, std::string* out) {
  const fs::path log = dir_ / "cli.out";
  const std::string cmd = std::string("'") + IMPASTO_CLI + "' " + args + " > '" + log.string() + "' 2>&1";
  const int rc = std::system(cmd.c_str());
  if (out) {
    std::ifstream in(log);
    std::stringstream ss;
    ss << in.rdbuf();
    *out = ss.str();
  }
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

nlohmann::json BoothTest::WaitResult(const std::string& name, milliseconds timeout, bool* ok) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    for (const char* sub : {"done", "failed"}) {
      const fs::path p = spool_ / sub / (name + ".result.json");
      // The job file moves in after its result: wait for both so the filing is complete.
      if (fs::exists(p) && fs::exists(spool_ / sub / (name + ".json"))) {
        if (ok) *ok = std::string(sub) == "done";
        std::ifstream in(p);
        return nlohmann::json::parse(in, nullptr, false);
      }
    }
    std::this_thread::sleep_for(milliseconds(10));
  }
  return nullptr;
}

unsigned BoothTest::SimLamps() {
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::snprintf(a.sun_path, sizeof a.sun_path, "%s", control_.c_str());
  unsigned lamps = 0xFFFF;
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && write(fd, "get\n", 4) == 4) {
    std::string line;
    char ch;
    while (read(fd, &ch, 1) == 1 && ch != '\n') line += ch;
    std::sscanf(line.c_str(), "lamps=0x%x", &lamps);
  }
  close(fd);
  return lamps;
}

std::string BoothTest::DaemonLog() const {
  std::ifstream in(dir_ / "impastod.log");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace impasto::daemon_test
