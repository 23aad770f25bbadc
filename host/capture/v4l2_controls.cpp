#include "capture/v4l2_controls.h"

#include <linux/videodev2.h>
#include <sys/ioctl.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>

namespace impasto::capture::v4l2 {

int Xioctl(int fd, unsigned long request, void* arg) {
  int r;
  do {
    r = ::ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

namespace {

// A control as the device describes it; absent when the device has no such control (EINVAL)
// or marks it disabled.
std::optional<v4l2_queryctrl> Query(int fd, uint32_t id) {
  v4l2_queryctrl q{};
  q.id = id;
  if (Xioctl(fd, VIDIOC_QUERYCTRL, &q) < 0) return std::nullopt;
  if (q.flags & V4L2_CTRL_FLAG_DISABLED) return std::nullopt;
  return q;
}

// 10000 -> "10000", 2.5 -> "2.5" (std::to_string would print six decimals).
std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string Label(const char* cid, const v4l2_queryctrl& q) {
  return std::string(cid) + " (\"" + reinterpret_cast<const char*>(q.name) + "\")";
}

Result<int32_t> Get(int fd, const std::string& device, const char* cid, uint32_t id) {
  v4l2_control c{};
  c.id = id;
  if (Xioctl(fd, VIDIOC_G_CTRL, &c) < 0) {
    return MakeError(ErrorCode::kDevice,
                     std::string("cannot read ") + cid + ": " + std::strerror(errno), device);
  }
  return c.value;
}

// Sets and reads back; the read-back is the value the device holds.
Result<int32_t> SetAndReadBack(int fd, const std::string& device, const char* cid, uint32_t id,
                               int32_t value) {
  v4l2_control c{};
  c.id = id;
  c.value = value;
  if (Xioctl(fd, VIDIOC_S_CTRL, &c) < 0) {
    return MakeError(ErrorCode::kDevice,
                     std::string("cannot set ") + cid + " to " + std::to_string(value) + ": " +
                         std::strerror(errno),
                     device);
  }
  return Get(fd, device, cid, id);
}

// An automatic mode switched to `manual_value`.  Absent control: nothing automatic, OK.
Status SwitchOffAuto(int fd, const std::string& device, const char* cid, uint32_t id,
                     int32_t manual_value, const char* manual_name) {
  const std::optional<v4l2_queryctrl> q = Query(fd, id);
  if (!q) return OkStatus();
  IMPASTO_ASSIGN_OR_RETURN(int32_t now, Get(fd, device, cid, id));
  if (now == manual_value) return OkStatus();
  const std::string refused =
      Label(cid, *q) + " is in automatic mode (" + std::to_string(now) + ") and ";
  if (q->flags & V4L2_CTRL_FLAG_READ_ONLY) {
    return MakeError(ErrorCode::kUnsupported,
                     refused + "read-only: the camera would choose, the booth needs " + manual_name,
                     device);
  }
  Result<int32_t> back = SetAndReadBack(fd, device, cid, id, manual_value);
  if (!back.ok() || *back != manual_value) {
    return MakeError(
        ErrorCode::kUnsupported,
        refused + "cannot be switched to " + manual_name + " (" +
            (back.ok() ? "reads back " + std::to_string(*back) : back.error().message) + ")",
        device);
  }
  return OkStatus();
}

// A manual value: `wanted` (> 0, in control units) set and read back, or (wanted == 0) the
// current value read back.  Returns the value held, or nullopt when the control is absent.
Result<std::optional<int32_t>> FixValue(int fd, const std::string& device, const char* cid,
                                        uint32_t id, std::optional<int32_t> wanted,
                                        const std::string& wanted_text) {
  const std::optional<v4l2_queryctrl> q = Query(fd, id);
  if (!q) {
    if (wanted) {
      return MakeError(ErrorCode::kUnsupported,
                       std::string("the device has no ") + cid + ", so " + wanted_text +
                           " cannot be set (ask for 0 to accept the device's own fixed value, "
                           "recorded as unknown)",
                       device);
    }
    return std::optional<int32_t>();
  }
  if (!wanted) {
    IMPASTO_ASSIGN_OR_RETURN(int32_t held, Get(fd, device, cid, id));
    return std::optional<int32_t>(held);
  }
  if (*wanted < q->minimum || *wanted > q->maximum) {
    return MakeError(ErrorCode::kOutOfRange,
                     wanted_text + " is " + std::to_string(*wanted) + " in " + Label(cid, *q) +
                         " units, outside its range " + std::to_string(q->minimum) + ".." +
                         std::to_string(q->maximum),
                     device);
  }
  IMPASTO_ASSIGN_OR_RETURN(int32_t held, SetAndReadBack(fd, device, cid, id, *wanted));
  if (held != *wanted) {
    return MakeError(ErrorCode::kDevice,
                     Label(cid, *q) + " set to " + std::to_string(*wanted) + " reads back " +
                         std::to_string(held),
                     device);
  }
  return std::optional<int32_t>(held);
}

Status FixAutoModes(int fd, const std::string& device) {
  IMPASTO_RETURN_IF_ERROR(SwitchOffAuto(fd, device, "V4L2_CID_EXPOSURE_AUTO",
                                        V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL,
                                        "V4L2_EXPOSURE_MANUAL"));
  IMPASTO_RETURN_IF_ERROR(
      SwitchOffAuto(fd, device, "V4L2_CID_AUTOGAIN", V4L2_CID_AUTOGAIN, 0, "off"));
  IMPASTO_RETURN_IF_ERROR(SwitchOffAuto(fd, device, "V4L2_CID_AUTO_WHITE_BALANCE",
                                        V4L2_CID_AUTO_WHITE_BALANCE, 0, "off"));
  return OkStatus();
}

}  // namespace

Result<FixedControls> FixControls(int fd, const std::string& device,
                                  const CaptureSettings& settings) {
  // Automatic modes first: in an auto cluster the manual controls are inactive (and may
  // ignore writes) until the automatic one is off.
  IMPASTO_RETURN_IF_ERROR(FixAutoModes(fd, device));
  FixedControls out;

  std::optional<int32_t> exposure_units;  // 100 µs units
  if (settings.exposure_us > 0) {
    exposure_units = static_cast<int32_t>(std::lround(settings.exposure_us / 100.0));
  }
  IMPASTO_ASSIGN_OR_RETURN(
      std::optional<int32_t> exposure,
      FixValue(fd, device, "V4L2_CID_EXPOSURE_ABSOLUTE", V4L2_CID_EXPOSURE_ABSOLUTE, exposure_units,
               "exposure " + Number(settings.exposure_us) + " us"));
  if (exposure) {
    out.exposure_us = *exposure * 100.0;
  } else {
    out.notes.push_back(
        "no V4L2_CID_EXPOSURE_ABSOLUTE control: exposure is the device's own and unknown "
        "(recorded as 0)");
  }

  std::optional<int32_t> gain_code;
  if (settings.analogue_gain > 0) {
    gain_code = static_cast<int32_t>(std::lround(settings.analogue_gain));
  }
  const std::string gain_text = "gain code " + Number(settings.analogue_gain);
  const bool analogue = Query(fd, V4L2_CID_ANALOGUE_GAIN).has_value();
  const char* gain_cid = analogue ? "V4L2_CID_ANALOGUE_GAIN" : "V4L2_CID_GAIN";
  IMPASTO_ASSIGN_OR_RETURN(
      std::optional<int32_t> gain,
      FixValue(fd, device, gain_cid, analogue ? V4L2_CID_ANALOGUE_GAIN : V4L2_CID_GAIN, gain_code,
               gain_text));
  if (gain) {
    out.analogue_gain = *gain;
    out.gain_control = gain_cid;
  } else {
    out.notes.push_back(
        "no V4L2_CID_ANALOGUE_GAIN or V4L2_CID_GAIN control: gain is the device's own and "
        "unknown (recorded as 0)");
  }
  if (!Query(fd, V4L2_CID_AUTO_WHITE_BALANCE) && !Query(fd, V4L2_CID_WHITE_BALANCE_TEMPERATURE)) {
    out.notes.push_back("no white-balance control: colour gains are the device's own");
  }
  return out;
}

}  // namespace impasto::capture::v4l2
