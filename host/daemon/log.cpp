// impastod's log on spdlog's stderr sinks (log.h says what a line looks like).
#include "daemon/log.h"

#include <spdlog/logger.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <memory>
#include <mutex>
#include <string_view>

namespace impasto::daemon::log {
namespace {

// sd-daemon(3): a line starting "<N>" on a journald stream is logged at syslog priority N.
const char* SyslogPrefix(spdlog::level::level_enum level) {
  switch (level) {
    case spdlog::level::trace:
    case spdlog::level::debug:
      return "<7>";  // LOG_DEBUG
    case spdlog::level::info:
      return "<6>";  // LOG_INFO
    case spdlog::level::warn:
      return "<4>";  // LOG_WARNING
    case spdlog::level::err:
      return "<3>";  // LOG_ERR
    case spdlog::level::critical:
      return "<2>";  // LOG_CRIT
    default:
      return "<6>";
  }
}

// The pattern flag %* : the message's syslog priority prefix.
class SyslogPriorityFlag final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&,
              spdlog::memory_buf_t& dest) override {
    const std::string_view prefix = SyslogPrefix(msg.level);
    dest.append(prefix.data(), prefix.data() + prefix.size());
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return std::make_unique<SyslogPriorityFlag>();
  }
};

constexpr const char* kTimedPattern = "%Y-%m-%dT%H:%M:%S.%eZ impastod %^%l%$: %v";

std::shared_ptr<spdlog::logger> MakeLogger(Style style) {
  std::shared_ptr<spdlog::sinks::sink> sink;
  auto formatter = std::make_unique<spdlog::pattern_formatter>(spdlog::pattern_time_type::utc);
  switch (style) {
    case Style::kJournal:
      sink = std::make_shared<spdlog::sinks::stderr_sink_mt>();
      formatter->add_flag<SyslogPriorityFlag>('*').set_pattern("%*%v");
      break;
    case Style::kTerminal:
      sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
      formatter->set_pattern(kTimedPattern);
      break;
    case Style::kPlain:
      sink = std::make_shared<spdlog::sinks::stderr_sink_mt>();
      formatter->set_pattern(kTimedPattern);
      break;
  }
  sink->set_formatter(std::move(formatter));
  auto logger = std::make_shared<spdlog::logger>("impastod", std::move(sink));
  logger->set_level(spdlog::level::trace);  // the level is applied in Write()
  logger->flush_on(spdlog::level::trace);   // each line reaches stderr at once
  return logger;
}

// The process's log: created at the first message, replaced only by Reopen().
struct State {
  std::mutex mu;
  std::shared_ptr<spdlog::logger> logger;  // guarded by mu; null until first use
  std::atomic<int> level{spdlog::level::info};
};

State& TheState() {
  static State state;
  return state;
}

std::shared_ptr<spdlog::logger> Logger() {
  State& s = TheState();
  std::lock_guard<std::mutex> lock(s.mu);
  if (!s.logger) {
    try {
      s.logger = MakeLogger(StyleFor(STDERR_FILENO));
    } catch (const std::exception& e) {  // spdlog reports sink failures by exception
      std::fprintf(stderr, "impastod: cannot set up logging (%s); logging with fprintf\n",
                   e.what());
    }
  }
  return s.logger;
}

void Write(spdlog::level::level_enum level, const std::string& message) {
  if (level < TheState().level.load()) return;
  const std::shared_ptr<spdlog::logger> logger = Logger();
  // One record per line: journald gives each line its own priority, and a continuation line
  // without the prefix would be logged at the default (info) priority.
  std::string_view rest = message;
  if (!rest.empty() && rest.back() == '\n') rest.remove_suffix(1);
  while (true) {
    const size_t nl = rest.find('\n');
    const std::string_view line = rest.substr(0, nl);
    if (logger) {
      logger->log(level, spdlog::string_view_t(line.data(), line.size()));
    } else {
      std::fprintf(stderr, "impastod: %.*s\n", static_cast<int>(line.size()), line.data());
    }
    if (nl == std::string_view::npos) break;
    rest.remove_prefix(nl + 1);
  }
}

}  // namespace

void Debug(const std::string& message) { Write(spdlog::level::debug, message); }
void Info(const std::string& message) { Write(spdlog::level::info, message); }
void Warn(const std::string& message) { Write(spdlog::level::warn, message); }
void Error(const std::string& message) { Write(spdlog::level::err, message); }

bool SetLevel(const std::string& name) {
  spdlog::level::level_enum level;
  if (name == "debug") {
    level = spdlog::level::debug;
  } else if (name == "info") {
    level = spdlog::level::info;
  } else if (name == "warn") {
    level = spdlog::level::warn;
  } else if (name == "error") {
    level = spdlog::level::err;
  } else {
    return false;
  }
  TheState().level.store(level);
  return true;
}

Style StyleFor(int fd) {
  struct stat st {};
  if (::fstat(fd, &st) != 0) return Style::kPlain;
  // systemd sets JOURNAL_STREAM=DEV:INO for the stream it connected; a child whose stderr was
  // redirected elsewhere inherits the variable, hence the comparison (sd-daemon(3),
  // systemd.exec(5)).
  if (const char* js = std::getenv("JOURNAL_STREAM"); js != nullptr) {
    char* end = nullptr;
    const unsigned long long dev = std::strtoull(js, &end, 10);
    if (end != js && *end == ':') {
      const char* ino_text = end + 1;
      const unsigned long long ino = std::strtoull(ino_text, &end, 10);
      if (end != ino_text && *end == '\0' && dev == static_cast<unsigned long long>(st.st_dev) &&
          ino == static_cast<unsigned long long>(st.st_ino)) {
        return Style::kJournal;
      }
    }
  }
  return ::isatty(fd) ? Style::kTerminal : Style::kPlain;
}

void Reopen() {
  State& s = TheState();
  std::lock_guard<std::mutex> lock(s.mu);
  s.logger.reset();  // the next message makes a new one
}

}  // namespace impasto::daemon::log
