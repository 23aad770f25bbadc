#include "protocol/names.h"

#include "protocol/messages.h"

const char* impasto_state_name(uint8_t state) {
  switch (state) {
    case IMPASTO_STATE_IDLE: return "idle";
    case IMPASTO_STATE_SETTLING: return "settling";
    case IMPASTO_STATE_TRIGGERING: return "triggering";
    case IMPASTO_STATE_EXPOSING: return "exposing";
    case IMPASTO_STATE_SHUTDOWN: return "shutdown";
    case IMPASTO_STATE_MANUAL: return "manual";
    default: return "unknown state";
  }
}

const char* impasto_shutdown_reason_name(uint8_t reason) {
  switch (reason) {
    case IMPASTO_SHUTDOWN_NONE: return "none";
    case IMPASTO_SHUTDOWN_HEARTBEAT_LOST: return "host heartbeat lost";
    case IMPASTO_SHUTDOWN_DOOR_OPEN: return "door opened";
    case IMPASTO_SHUTDOWN_MAX_ON_TIME: return "lamp on-time limit";
    case IMPASTO_SHUTDOWN_WATCHDOG_RESET: return "watchdog reset";
    case IMPASTO_SHUTDOWN_INTERNAL: return "internal error";
    case IMPASTO_SHUTDOWN_LAMP_STUCK_ON: return "lamp current while all lamps off (stuck lamp)";
    case IMPASTO_SHUTDOWN_OVERCURRENT: return "lamp current above the lit lamps' band";
    case IMPASTO_SHUTDOWN_DOSE_BUDGET: return "lamp rolling dose budget spent";
    case IMPASTO_SHUTDOWN_BROWNOUT_RESET: return "brown-out reset";
    case IMPASTO_SHUTDOWN_UNKNOWN_RESET: return "reset of unknown cause";
    default: return "unknown reason";
  }
}

const char* impasto_nak_reason_name(uint8_t reason) {
  switch (reason) {
    case IMPASTO_NAK_BAD_FRAME: return "bad frame";
    case IMPASTO_NAK_UNKNOWN_ID: return "unknown message id";
    case IMPASTO_NAK_BAD_LENGTH: return "bad payload length or value";
    case IMPASTO_NAK_BAD_LAMP: return "lamp index out of range";
    case IMPASTO_NAK_BAD_DURATION: return "duration out of range";
    case IMPASTO_NAK_BAD_STEP: return "step index or count out of range, or step not loaded";
    case IMPASTO_NAK_BUSY: return "busy (a sequence or manual lamp is active)";
    case IMPASTO_NAK_SHUT_DOWN: return "controller is shut down (clear it first)";
    case IMPASTO_NAK_NOT_ARMED: return "no heartbeat yet";
    case IMPASTO_NAK_BAD_MAGIC: return "bad clear magic";
    case IMPASTO_NAK_SCHEMA_MISMATCH: return "no matching IDENTIFY yet";
    case IMPASTO_NAK_DOOR_OPEN: return "door is open";
    case IMPASTO_NAK_NOT_SHUT_DOWN: return "not shut down";
    case IMPASTO_NAK_STALE: return "stale command, not executed (superseded by ABORT or a new session)";
    case IMPASTO_NAK_ABOVE_CEILING: return "limit above the firmware's compiled ceiling";
    case IMPASTO_NAK_LAMP_RESTING: return "lamp within its minimum off-time";
    case IMPASTO_NAK_DOSE_BUDGET: return "would exceed the lamp's rolling dose budget";
    default: return "unknown NAK reason";
  }
}

const char* impasto_reset_cause_name(uint8_t cause) {
  switch (cause) {
    case IMPASTO_RESET_UNKNOWN: return "unknown";
    case IMPASTO_RESET_POWER_ON: return "power-on";
    case IMPASTO_RESET_PIN: return "reset pin";
    case IMPASTO_RESET_SOFTWARE: return "software";
    case IMPASTO_RESET_WATCHDOG: return "watchdog";
    case IMPASTO_RESET_BROWNOUT: return "brown-out";
    case IMPASTO_RESET_LOW_POWER: return "low-power";
    default: return "unknown cause";
  }
}
