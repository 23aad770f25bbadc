// impastod's log: syslog priority prefixes when stderr is the journald stream systemd names in
// JOURNAL_STREAM, a UTC time and the level otherwise; levels filter; messages are not format
// strings.
#include "daemon/log.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <regex>
#include <string>

namespace impasto::daemon {
namespace {

// Runs `body` with fd 2 on a pipe (JOURNAL_STREAM naming that pipe when `journal`) and returns
// what it logged.
template <typename Body>
std::string Capture(bool journal, Body body) {
  int p[2];
  if (::pipe(p) != 0) return "pipe failed";
  const int saved = ::dup(STDERR_FILENO);
  ::dup2(p[1], STDERR_FILENO);
  if (journal) {
    struct stat st {};
    ::fstat(STDERR_FILENO, &st);
    const std::string id = std::to_string(st.st_dev) + ":" + std::to_string(st.st_ino);
    ::setenv("JOURNAL_STREAM", id.c_str(), 1);
  } else {
    ::unsetenv("JOURNAL_STREAM");
  }
  log::Reopen();
  body();
  ::dup2(saved, STDERR_FILENO);
  ::close(saved);
  ::close(p[1]);
  ::unsetenv("JOURNAL_STREAM");
  log::Reopen();
  std::string text;
  char buf[4096];
  for (ssize_t n; (n = ::read(p[0], buf, sizeof buf)) > 0;) {
    text.append(buf, static_cast<size_t>(n));
  }
  ::close(p[0]);
  return text;
}

TEST(DaemonLog, JournalStreamLinesCarryTheirSyslogPriorityEachLine) {
  const std::string text = Capture(true, [] {
    EXPECT_EQ(log::StyleFor(STDERR_FILENO), log::Style::kJournal);
    ASSERT_TRUE(log::SetLevel("debug"));
    log::Warn("link lost\nretrying");
    log::Info("running");
    log::Error("cannot start");
    log::Debug("tick");
    ASSERT_TRUE(log::SetLevel("warn"));
    log::Info("dropped below the level");
    ASSERT_TRUE(log::SetLevel("info"));
  });
  EXPECT_EQ(text, "<4>link lost\n<4>retrying\n<6>running\n<3>cannot start\n<7>tick\n");
}

TEST(DaemonLog, ElsewhereLinesCarryUtcTimeAndLevelAndBracesPassThrough) {
  const std::string text = Capture(false, [] {
    EXPECT_EQ(log::StyleFor(STDERR_FILENO), log::Style::kPlain);
    log::Warn("job {name} failed: 100 %");
  });
  EXPECT_TRUE(std::regex_match(
      text, std::regex(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z impastod warning: )"
                       R"(job \{name\} failed: 100 %\n)")))
      << text;
}

TEST(DaemonLog, JournalStreamNamingAnotherFileIsIgnored) {
  ::setenv("JOURNAL_STREAM", "1:2", 1);  // inherited from a unit, but stderr was redirected
  int p[2];
  ASSERT_EQ(::pipe(p), 0);
  EXPECT_EQ(log::StyleFor(p[1]), log::Style::kPlain);
  ::setenv("JOURNAL_STREAM", "garbage", 1);
  EXPECT_EQ(log::StyleFor(p[1]), log::Style::kPlain);
  ::unsetenv("JOURNAL_STREAM");
  ::close(p[0]);
  ::close(p[1]);
}

TEST(DaemonLog, UnknownLevelNameIsRefused) {
  EXPECT_FALSE(log::SetLevel("verbose"));
  EXPECT_FALSE(log::SetLevel("warning"));  // the option's names are debug|info|warn|error
  EXPECT_TRUE(log::SetLevel("info"));
}

}  // namespace
}  // namespace impasto::daemon
