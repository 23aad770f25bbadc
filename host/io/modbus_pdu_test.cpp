// PDU decoding and replies against the worked examples of the Modbus Application Protocol
// Specification v1.1b3 (sections 6.3, 6.5, 6.6, 6.11, 6.12) and its exception rules.
#include "io/modbus_pdu.h"

#include <gtest/gtest.h>

namespace impasto::io::modbus {
namespace {

using Bytes = std::vector<uint8_t>;

// A block large enough for the specification's example addresses.
constexpr int kBig = 0x200;

Request Ok(const Bytes& pdu, int coils = kBig, int registers = kBig) {
  auto d = Decode(pdu, coils, registers);
  EXPECT_TRUE(std::holds_alternative<Request>(d));
  return std::holds_alternative<Request>(d) ? std::get<Request>(d) : Request{};
}

Bytes Ex(const Bytes& pdu, int coils = kBig, int registers = kBig) {
  auto d = Decode(pdu, coils, registers);
  EXPECT_TRUE(std::holds_alternative<Bytes>(d));
  return std::holds_alternative<Bytes>(d) ? std::get<Bytes>(d) : Bytes{};
}

TEST(ModbusPduTest, SpecificationExamplesDecodeAndReplyByteForByte) {
  // 6.3: read 3 holding registers from 0x006B; reply 555, 0, 100.
  const Request read = Ok({0x03, 0x00, 0x6B, 0x00, 0x03});
  EXPECT_EQ(read.address, 0x6B);
  EXPECT_EQ(read.quantity, 3);
  const std::vector<uint16_t> values = {0x022B, 0x0000, 0x0064};
  EXPECT_EQ(ReadRegistersReply(0x03, values),
            (Bytes{0x03, 0x06, 0x02, 0x2B, 0x00, 0x00, 0x00, 0x64}));
  // 6.5: coil 173 ON; the reply echoes the request.
  const Bytes coil = {0x05, 0x00, 0xAC, 0xFF, 0x00};
  EXPECT_EQ(Ok(coil).values, (std::vector<uint16_t>{1}));
  EXPECT_EQ(WriteReply(Ok(coil)), coil);
  // 6.6: register 1 := 3; echoed.
  const Bytes reg = {0x06, 0x00, 0x01, 0x00, 0x03};
  EXPECT_EQ(WriteReply(Ok(reg)), reg);
  // 6.11: ten coils from 20 (0x13) = CD 01: 1,0,1,1,0,0,1,1, 1,0.
  const Request coils = Ok({0x0F, 0x00, 0x13, 0x00, 0x0A, 0x02, 0xCD, 0x01});
  EXPECT_EQ(coils.values, (std::vector<uint16_t>{1, 0, 1, 1, 0, 0, 1, 1, 1, 0}));
  EXPECT_EQ(WriteReply(coils), (Bytes{0x0F, 0x00, 0x13, 0x00, 0x0A}));
  // 6.12: two registers from 1 := 0x000A, 0x0102.
  const Request regs = Ok({0x10, 0x00, 0x01, 0x00, 0x02, 0x04, 0x00, 0x0A, 0x01, 0x02});
  EXPECT_EQ(regs.values, (std::vector<uint16_t>{0x000A, 0x0102}));
  EXPECT_EQ(WriteReply(regs), (Bytes{0x10, 0x00, 0x01, 0x00, 0x02}));
  // Coils read back as zeros, ceil(19 / 8) = 3 bytes.
  EXPECT_EQ(ReadCoilsReply(19), (Bytes{0x01, 0x03, 0x00, 0x00, 0x00}));
}

TEST(ModbusPduTest, FunctionsNotServedAreIllegalFunction) {
  // 02 discrete inputs, 0x11 report server id, 0x16 mask write, 0x17 read/write, 0x2B device id.
  for (uint8_t fc : {0x02, 0x07, 0x08, 0x11, 0x16, 0x17, 0x2B, 0x7F, 0x83}) {
    EXPECT_EQ(Ex({fc, 0x00, 0x00, 0x00, 0x01}), (Bytes{static_cast<uint8_t>(fc | 0x80), 0x01}))
        << static_cast<int>(fc);
  }
  EXPECT_TRUE(IsWriteFunction(kReadWriteMultipleRegisters));
  EXPECT_TRUE(IsWriteFunction(kMaskWriteRegister));
  EXPECT_FALSE(IsWriteFunction(kReadHoldingRegisters));
  EXPECT_FALSE(IsWriteFunction(kReportServerId));
}

TEST(ModbusPduTest, QuantityAndFormatAreCheckedBeforeTheAddress) {
  // Quantities at and past the specification's limits.
  EXPECT_EQ(Ex({0x03, 0x00, 0x00, 0x00, 0x00}), (Bytes{0x83, 0x03}));
  EXPECT_EQ(Ex({0x03, 0x00, 0x00, 0x00, 126}), (Bytes{0x83, 0x03}));
  EXPECT_EQ(Ok({0x04, 0x00, 0x00, 0x00, 125}).quantity, 125);
  EXPECT_EQ(Ex({0x01, 0x00, 0x00, 0x07, 0xD1}, 4000), (Bytes{0x81, 0x03}));  // 2001 coils
  // Past the end of a 10-register block, with a valid quantity: address, not value.
  EXPECT_EQ(Ex({0x03, 0x00, 0x09, 0x00, 0x02}, 2, 10), (Bytes{0x83, 0x02}));
  EXPECT_EQ(Ok({0x03, 0x00, 0x09, 0x00, 0x01}, 2, 10).address, 9);
  // Both wrong: the quantity wins (spec 6.3 state diagram).
  EXPECT_EQ(Ex({0x03, 0x00, 0x09, 0x00, 0x00}, 2, 10), (Bytes{0x83, 0x03}));
  // A coil value other than FF00 / 0000.
  EXPECT_EQ(Ex({0x05, 0x00, 0x00, 0x00, 0x01}), (Bytes{0x85, 0x03}));
  // Byte counts that disagree with the quantity or with the PDU's length.
  EXPECT_EQ(Ex({0x10, 0x00, 0x01, 0x00, 0x02, 0x03, 0x00, 0x0A, 0x01}), (Bytes{0x90, 0x03}));
  EXPECT_EQ(Ex({0x10, 0x00, 0x01, 0x00, 0x02, 0x04, 0x00, 0x0A}), (Bytes{0x90, 0x03}));
  EXPECT_EQ(Ex({0x0F, 0x00, 0x00, 0x00, 0x09, 0x01, 0xFF}), (Bytes{0x8F, 0x03}));
  // Truncated requests.
  EXPECT_EQ(Ex({0x03, 0x00, 0x00, 0x00}), (Bytes{0x83, 0x03}));
  EXPECT_EQ(Ex({0x06, 0x00}), (Bytes{0x86, 0x03}));
}

}  // namespace
}  // namespace impasto::io::modbus
