// `impastod --check-config`: what a loaded configuration would use, checked without starting
// the daemon, so a person installing a booth learns of a missing device, an unwritable folder
// or a taken port before the overnight run does.  Run it as the user the service runs as
// (`sudo -u impasto impastod --check-config ...`): permissions are checked for the caller.
//
// Nothing is opened that could disturb the hardware: the serial port and camera are only
// stat()ed and access()ed (opening a serial port may reset a board), the controller socket is
// not connected to.  Folders are tested by creating and removing a temporary file; a folder
// that does not exist is not created, only its nearest existing parent is tested.  The panel
// port is tested by binding it and closing it again.
#pragma once

#include <string>
#include <vector>

#include "daemon/config.h"

namespace impasto::daemon {

struct ConfigCheck {
  std::string item;  // "rig", "camera", "calibration", "spool", "output", "modbus", ...
  bool ok = false;
  std::string detail;  // what would be used, or what is wrong and what to do about it
};

// One entry per item, in the order above (the configuration file first when it has one).
std::vector<ConfigCheck> CheckConfig(const DaemonConfig& config);

// "ok rig: serial device /dev/ttyACM0 ..." or "FAIL rig: ..." (no newline).
std::string FormatCheck(const ConfigCheck& check);

bool AllOk(const std::vector<ConfigCheck>& checks);

}  // namespace impasto::daemon
