// Modbus PDUs the panel serves (Modbus Application Protocol Specification v1.1b3): function
// codes, exception codes, request decoding with the specification's checks in its order
// (function -> quantity and format -> address; section 6 state diagrams), and reply building.
// Pure functions; modbus_panel.cpp decides what a valid request does.
#pragma once

#include <cstdint>
#include <span>
#include <variant>
#include <vector>

namespace impasto::io::modbus {

inline constexpr uint8_t kReadCoils = 0x01;
inline constexpr uint8_t kReadDiscreteInputs = 0x02;
inline constexpr uint8_t kReadHoldingRegisters = 0x03;
inline constexpr uint8_t kReadInputRegisters = 0x04;
inline constexpr uint8_t kWriteSingleCoil = 0x05;
inline constexpr uint8_t kWriteSingleRegister = 0x06;
inline constexpr uint8_t kWriteMultipleCoils = 0x0F;
inline constexpr uint8_t kWriteMultipleRegisters = 0x10;
inline constexpr uint8_t kReportServerId = 0x11;
inline constexpr uint8_t kMaskWriteRegister = 0x16;
inline constexpr uint8_t kReadWriteMultipleRegisters = 0x17;

inline constexpr uint8_t kIllegalFunction = 0x01;
inline constexpr uint8_t kIllegalDataAddress = 0x02;
inline constexpr uint8_t kIllegalDataValue = 0x03;
inline constexpr uint8_t kServerDeviceFailure = 0x04;
inline constexpr uint8_t kServerDeviceBusy = 0x06;

// Functions that change server data (spec 6.5, 6.6, 6.11, 6.12, 6.16, 6.17): refused for a peer
// that may not write, whether or not this server serves them.
bool IsWriteFunction(uint8_t function);

// function | 0x80, code.
std::vector<uint8_t> ExceptionPdu(uint8_t function, uint8_t code);

struct Request {
  uint8_t function = 0;
  uint16_t address = 0;
  uint16_t quantity = 0;
  // Written values: registers for 06/16, coil states (0 or 1) for 05/15.
  std::vector<uint16_t> values;
};

// Decodes a served function (01, 03, 04, 05, 06, 15, 16) and checks its quantity, format and
// that [address, address + quantity) lies within the coil or register block.  Anything else,
// or a malformed request, is the exception PDU to send.
std::variant<Request, std::vector<uint8_t>> Decode(std::span<const uint8_t> pdu, int coil_count,
                                                   int register_count);

// 01 reply with every coil 0 (the panel's coils read back 0).
std::vector<uint8_t> ReadCoilsReply(uint16_t quantity);
// 03/04 reply with these register values (big-endian within each register).
std::vector<uint8_t> ReadRegistersReply(uint8_t function, std::span<const uint16_t> values);
// The normal reply to a write: 05/06 echo address and value, 15/16 address and quantity.
std::vector<uint8_t> WriteReply(const Request& request);

}  // namespace impasto::io::modbus
