// Fuzzes io::modbus::Decode, the first code that sees a Modbus/TCP peer's bytes.
// Input: byte 0 and 1 set the panel's coil and register counts (0..255 each, so the address
// checks are exercised at both ends), the rest is the PDU.  Invariants beyond "no crash":
//   - a refusal is a 2-byte exception PDU: function | 0x80, code 01, 02 or 03 (spec 7);
//   - an accepted request lies inside its block, has quantity >= 1 and one value per written
//     coil or register;
//   - round trip: the request encoded again (Encode below, from the spec's PDU layouts)
//     decodes to the same request;
//   - its reply fits a 253-byte PDU (spec 4.1), and a single write's reply echoes the request.
#include <cstddef>
#include <cstdint>
#include <span>
#include <variant>
#include <vector>

#include "fuzz_util.h"
#include "io/modbus_pdu.h"

namespace {
namespace mb = impasto::io::modbus;

void Put(std::vector<uint8_t>& out, uint16_t v) {
  out.push_back(static_cast<uint8_t>(v >> 8));
  out.push_back(static_cast<uint8_t>(v & 0xFF));
}

// The request PDU as a client would send it (spec 6.1-6.12); unused coil bits are zero.
std::vector<uint8_t> Encode(const mb::Request& r) {
  std::vector<uint8_t> out{r.function};
  Put(out, r.address);
  switch (r.function) {
    case mb::kWriteSingleCoil: Put(out, r.values.at(0) != 0 ? 0xFF00 : 0x0000); break;
    case mb::kWriteSingleRegister: Put(out, r.values.at(0)); break;
    case mb::kWriteMultipleCoils: {
      Put(out, r.quantity);
      std::vector<uint8_t> bits((r.quantity + 7u) / 8u, 0);
      for (size_t i = 0; i < r.values.size(); ++i) {
        if (r.values[i] != 0) bits[i / 8] |= static_cast<uint8_t>(1u << (i % 8));
      }
      out.push_back(static_cast<uint8_t>(bits.size()));
      out.insert(out.end(), bits.begin(), bits.end());
      break;
    }
    case mb::kWriteMultipleRegisters:
      Put(out, r.quantity);
      out.push_back(static_cast<uint8_t>(2 * r.values.size()));
      for (uint16_t v : r.values) Put(out, v);
      break;
    default: Put(out, r.quantity); break;  // the reads
  }
  return out;
}

bool Same(const mb::Request& a, const mb::Request& b) {
  return a.function == b.function && a.address == b.address && a.quantity == b.quantity &&
         a.values == b.values;
}

void CheckReply(const mb::Request& r, std::span<const uint8_t> pdu) {
  std::vector<uint8_t> reply;
  if (r.function == mb::kReadCoils) {
    reply = mb::ReadCoilsReply(r.quantity);
  } else if (r.function == mb::kReadHoldingRegisters || r.function == mb::kReadInputRegisters) {
    const std::vector<uint16_t> values(r.quantity, 0xBEEF);
    reply = mb::ReadRegistersReply(r.function, values);
    FUZZ_CHECK(reply.size() == 2u + 2u * r.quantity, "register reply length");
  } else {
    reply = mb::WriteReply(r);
    FUZZ_CHECK(reply.size() == 5, "write reply length");
    if (r.function == mb::kWriteSingleCoil || r.function == mb::kWriteSingleRegister) {
      FUZZ_CHECK(std::vector<uint8_t>(pdu.begin(), pdu.end()) == reply, "single write echo");
    }
  }
  FUZZ_CHECK(reply.size() <= 253 && reply[0] == r.function, "reply PDU");
  FUZZ_CHECK(reply[1] == reply.size() - 2 || reply.size() == 5, "reply byte count");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 2) return 0;
  const int coils = data[0];
  const int registers = data[1];
  const std::span<const uint8_t> pdu(data + 2, size - 2);
  const auto decoded = mb::Decode(pdu, coils, registers);
  if (const auto* ex = std::get_if<std::vector<uint8_t>>(&decoded)) {
    FUZZ_CHECK(ex->size() == 2, "exception length");
    FUZZ_CHECK((*ex)[0] == ((pdu.empty() ? 0 : pdu[0]) | 0x80), "exception function byte");
    FUZZ_CHECK((*ex)[1] == mb::kIllegalFunction || (*ex)[1] == mb::kIllegalDataAddress ||
                   (*ex)[1] == mb::kIllegalDataValue,
               "exception code");
    return 0;
  }
  const mb::Request& r = std::get<mb::Request>(decoded);
  const bool coil_fn = r.function == mb::kReadCoils || r.function == mb::kWriteSingleCoil ||
                       r.function == mb::kWriteMultipleCoils;
  FUZZ_CHECK(r.quantity >= 1, "quantity");
  FUZZ_CHECK(int{r.address} + int{r.quantity} <= (coil_fn ? coils : registers), "block bounds");
  if (mb::IsWriteFunction(r.function)) {
    FUZZ_CHECK(r.values.size() == r.quantity, "one value per written item");
  } else {
    FUZZ_CHECK(r.values.empty(), "reads carry no values");
  }
  const std::vector<uint8_t> again = Encode(r);
  const auto redecoded = mb::Decode(again, coils, registers);
  const auto* r2 = std::get_if<mb::Request>(&redecoded);
  FUZZ_CHECK(r2 != nullptr && Same(r, *r2), "encode/decode round trip");
  CheckReply(r, pdu);
  return 0;
}
