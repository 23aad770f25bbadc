// impastod's log: syslog priority prefixes when stderr is the journald stream systemd names in
// JOURNAL_STREAM, a UTC time and the level otherwise; levels filter; messages are not format
// strings.
#include "daemon/log.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <cctype>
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
  // "YYYY-MM-DDTHH:MM:SS.mmmZ " then the rest, checked by shape (no <regex>: GCC 12 warns
  // about its internals in the sanitizer build).
  const std::string shape = "dddd-dd-ddTdd:dd:dd.dddZ ";
  ASSERT_GT(text.size(), shape.size()) << text;
  for (size_t i = 0; i < shape.size(); ++i) {
    if (shape[i] == 'd') EXPECT_TRUE(std::isdigit(static_cast<unsigned char>(text[i]))) << text;
    else EXPECT_EQ(text[i], shape[i]) << text;
  }
  EXPECT_EQ(text.substr(shape.size()), "impastod warning: job {name} failed: 100 %\n");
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
