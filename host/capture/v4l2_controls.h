// Fixed capture settings on a V4L2 device (CaptureSettings, capture.h): automatic exposure,
// gain and white balance switched off, exposure and gain set and read back.  Internal to
// host/capture: takes the open file descriptor of the V4L2 backend.
//
// Policy (docs/cameras.md):
//   * an automatic mode the device has but will not switch off is kUnsupported naming the
//     control: the camera would choose, which the booth never allows;
//   * a control the device lacks entirely is not an error: the device has nothing automatic
//     to switch off, so its value is fixed, but unknown: the applied value is recorded as 0
//     ("unknown") and a note says so;
//   * an explicit exposure or gain the device cannot set (no control) is kUnsupported: a
//     setting asked for and silently not applied would be written into the archive as true;
//   * a value outside the control's range is kOutOfRange naming the range; a value the
//     driver stores differently from what was set is kDevice (set X, reads back Y).
// Units: V4L2_CID_EXPOSURE_ABSOLUTE counts 100 µs (V4L2 spec, camera control IDs).  V4L2
// gain controls (V4L2_CID_ANALOGUE_GAIN, V4L2_CID_GAIN) are in driver-defined codes with no
// standard scale, so on V4L2 CaptureSettings::analogue_gain is written and read back as that
// code (see docs/cameras.md).
#pragma once

#include <string>
#include <vector>

#include "capture/capture.h"
#include "common/result.h"

namespace impasto::capture::v4l2 {

struct FixedControls {
  double exposure_us = 0.0;        // read back; 0 = the device has no exposure control
  double analogue_gain = 0.0;      // read back, in the device's gain code; 0 = no gain control
  std::string gain_control;        // "V4L2_CID_ANALOGUE_GAIN", "V4L2_CID_GAIN" or ""
  std::vector<std::string> notes;  // one sentence per thing that is fixed but unknown
};

Result<FixedControls> FixControls(int fd, const std::string& device,
                                  const CaptureSettings& settings);

// ioctl(2) retried on EINTR (a signal during a blocking call is not a device failure).
int Xioctl(int fd, unsigned long request, void* arg);

}  // namespace impasto::capture::v4l2
