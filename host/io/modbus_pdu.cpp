// Modbus PDU decoding and replies (Modbus Application Protocol Specification v1.1b3, 6.1-6.12).
#include "io/modbus_pdu.h"

namespace impasto::io::modbus {
namespace {

// Quantity limits of the specification (they keep every reply within a 253-byte PDU).
constexpr uint16_t kMaxReadBits = 2000;       // 6.1
constexpr uint16_t kMaxReadRegisters = 125;   // 6.3, 6.4
constexpr uint16_t kMaxWriteBits = 0x07B0;    // 6.11: 1968
constexpr uint16_t kMaxWriteRegisters = 123;  // 6.12

uint16_t Word(std::span<const uint8_t> p, size_t at) {
  return static_cast<uint16_t>(p[at] << 8 | p[at + 1]);
}

void PutWord(std::vector<uint8_t>& out, uint16_t v) {
  out.push_back(static_cast<uint8_t>(v >> 8));
  out.push_back(static_cast<uint8_t>(v & 0xFF));
}

}  // namespace

bool IsWriteFunction(uint8_t function) {
  return function == kWriteSingleCoil || function == kWriteSingleRegister ||
         function == kWriteMultipleCoils || function == kWriteMultipleRegisters ||
         function == kMaskWriteRegister || function == kReadWriteMultipleRegisters;
}

std::vector<uint8_t> ExceptionPdu(uint8_t function, uint8_t code) {
  return {static_cast<uint8_t>(function | 0x80), code};
}

std::variant<Request, std::vector<uint8_t>> Decode(std::span<const uint8_t> pdu, int coil_count,
                                                   int register_count) {
  if (pdu.empty()) return ExceptionPdu(0, kIllegalFunction);
  Request r;
  r.function = pdu[0];
  const auto bad_value = [&] { return ExceptionPdu(r.function, kIllegalDataValue); };
  int block = 0;
  switch (r.function) {
    case kReadCoils:
    case kReadHoldingRegisters:
    case kReadInputRegisters: {
      if (pdu.size() != 5) return bad_value();
      r.address = Word(pdu, 1);
      r.quantity = Word(pdu, 3);
      const uint16_t max = r.function == kReadCoils ? kMaxReadBits : kMaxReadRegisters;
      if (r.quantity < 1 || r.quantity > max) return bad_value();
      block = r.function == kReadCoils ? coil_count : register_count;
      break;
    }
    case kWriteSingleCoil: {
      if (pdu.size() != 5) return bad_value();
      r.address = Word(pdu, 1);
      r.quantity = 1;
      const uint16_t v = Word(pdu, 3);
      if (v != 0x0000 && v != 0xFF00) return bad_value();  // 6.5: ON is FF00, OFF 0000
      r.values = {static_cast<uint16_t>(v == 0xFF00 ? 1 : 0)};
      block = coil_count;
      break;
    }
    case kWriteSingleRegister:
      if (pdu.size() != 5) return bad_value();
      r.address = Word(pdu, 1);
      r.quantity = 1;
      r.values = {Word(pdu, 3)};
      block = register_count;
      break;
    case kWriteMultipleCoils: {
      if (pdu.size() < 6) return bad_value();
      r.address = Word(pdu, 1);
      r.quantity = Word(pdu, 3);
      const size_t bytes = pdu[5];
      if (r.quantity < 1 || r.quantity > kMaxWriteBits || bytes != (r.quantity + 7u) / 8u ||
          pdu.size() != 6 + bytes) {
        return bad_value();
      }
      for (uint16_t i = 0; i < r.quantity; ++i) {
        r.values.push_back(static_cast<uint16_t>((pdu[6 + i / 8] >> (i % 8)) & 1u));
      }
      block = coil_count;
      break;
    }
    case kWriteMultipleRegisters: {
      if (pdu.size() < 6) return bad_value();
      r.address = Word(pdu, 1);
      r.quantity = Word(pdu, 3);
      const size_t bytes = pdu[5];
      if (r.quantity < 1 || r.quantity > kMaxWriteRegisters || bytes != 2u * r.quantity ||
          pdu.size() != 6 + bytes) {
        return bad_value();
      }
      for (uint16_t i = 0; i < r.quantity; ++i) r.values.push_back(Word(pdu, 6 + 2u * i));
      block = register_count;
      break;
    }
    default:
      // 02 (no discrete inputs), 0x11 report server id, 0x16, 0x17, 0x2B and the rest.
      return ExceptionPdu(r.function, kIllegalFunction);
  }
  if (static_cast<int>(r.address) + static_cast<int>(r.quantity) > block) {
    return ExceptionPdu(r.function, kIllegalDataAddress);
  }
  return r;
}

std::vector<uint8_t> ReadCoilsReply(uint16_t quantity) {
  const size_t bytes = (quantity + 7u) / 8u;
  std::vector<uint8_t> out(2 + bytes, 0);
  out[0] = kReadCoils;
  out[1] = static_cast<uint8_t>(bytes);
  return out;
}

std::vector<uint8_t> ReadRegistersReply(uint8_t function, std::span<const uint16_t> values) {
  std::vector<uint8_t> out;
  out.reserve(2 + 2 * values.size());
  out.push_back(function);
  out.push_back(static_cast<uint8_t>(2 * values.size()));
  for (uint16_t v : values) PutWord(out, v);
  return out;
}

std::vector<uint8_t> WriteReply(const Request& request) {
  std::vector<uint8_t> out;
  out.reserve(5);
  out.push_back(request.function);
  PutWord(out, request.address);
  if (request.function == kWriteSingleCoil) {
    PutWord(out, request.values.at(0) != 0 ? 0xFF00 : 0x0000);
  } else if (request.function == kWriteSingleRegister) {
    PutWord(out, request.values.at(0));
  } else {
    PutWord(out, request.quantity);
  }
  return out;
}

}  // namespace impasto::io::modbus
