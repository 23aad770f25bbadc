// impastod's log: one line per message on stderr, which journald keeps when the daemon runs
// under systemd (dist/impastod.service).  What a line looks like depends on where stderr goes:
//   journald (JOURNAL_STREAM names stderr)  "<4>lamp controller not reachable ..."  — the
//       sd-daemon(3) priority prefix, so `journalctl -p warning` filters and colours by level;
//       no time (journald stamps every line itself)
//   a terminal                              "2026-12-21T10:00:00.123Z impastod warning: ..."
//                                           with the level coloured
//   anything else (a file, a pipe)          the terminal's form without colour
// A message with several lines is logged as several lines of the same level.  Thread-safe;
// never throws.
#pragma once

#include <string>

namespace impasto::daemon::log {

void Debug(const std::string& message);
void Info(const std::string& message);
void Warn(const std::string& message);
void Error(const std::string& message);

// "debug", "info" (the default), "warn" or "error": messages below it are dropped.  Any other
// name leaves the level as it was and returns false.
bool SetLevel(const std::string& name);

// How lines are written, chosen from what `fd` is (see above).
enum class Style { kJournal, kTerminal, kPlain };
Style StyleFor(int fd);

// Looks at stderr again (the style is otherwise chosen at the first message): for a caller
// that has redirected fd 2, such as a test.  The level is kept.
void Reopen();

}  // namespace impasto::daemon::log
