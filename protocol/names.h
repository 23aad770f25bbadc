/* Names for the protocol's enums, for logs and error messages. */
#ifndef IMPASTO_PROTOCOL_NAMES_H_
#define IMPASTO_PROTOCOL_NAMES_H_

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

const char* impasto_state_name(uint8_t state);
const char* impasto_shutdown_reason_name(uint8_t reason);
const char* impasto_nak_reason_name(uint8_t reason);
const char* impasto_reset_cause_name(uint8_t cause);

#ifdef __cplusplus
}
#endif
#endif /* IMPASTO_PROTOCOL_NAMES_H_ */
