// The Camera backends without hardware: libcamera enumeration on a machine with no cameras,
// V4L2 errors naming the device path, and the simulated camera replaying a stack in order.
#include "capture/capture.h"

#include <linux/videodev2.h>

#include <gtest/gtest.h>

#include <cmath>

#include "capture/v4l2_formats.h"
#include "imaging/stack_io.h"
#include "imaging/test_util.h"

namespace impasto::capture {
namespace {

TEST(LibcameraBackend, EnumerationReturnsAListTwiceWithoutCrashing) {
  if (!HaveLibcameraBackend()) {
    auto r = ListLibcameraCameras();
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.error().code, ErrorCode::kUnsupported);
    return;
  }
  // Twice: the shared CameraManager must be stopped and started again cleanly (libcamera
  // aborts the process on a second live manager).
  for (int round = 0; round < 2; ++round) {
    auto r = ListLibcameraCameras();
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    for (const CameraInfo& info : *r) {
      EXPECT_EQ(info.backend, "libcamera");
      EXPECT_FALSE(info.id.empty());
    }
  }
}

TEST(LibcameraBackend, OpeningAnUnknownIdIsNotFoundNamingTheId) {
  if (!HaveLibcameraBackend()) GTEST_SKIP() << "built without libcamera";
  auto cam = MakeLibcameraCamera("/base/no-such-sensor@0");
  Status s = cam->Open();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().code, ErrorCode::kNotFound);
  EXPECT_EQ(s.error().where, "/base/no-such-sensor@0");
  EXPECT_FALSE(cam->CaptureFrame(10).ok());
}

TEST(V4l2Backend, OpeningAMissingNodeNamesThePath) {
  const std::string path = "/dev/video-nonexistent";
  auto cam = MakeV4l2Camera(path);
  Status s = cam->Open();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().where, path);
  EXPECT_NE(s.error().ToString().find(path), std::string::npos);
  if (HaveV4l2Backend()) {
    EXPECT_EQ(s.error().code, ErrorCode::kDevice);
    EXPECT_NE(s.error().message.find("No such file"), std::string::npos) << s.error().message;
  }
  auto frame = cam->CaptureFrame(10);
  ASSERT_FALSE(frame.ok());
  EXPECT_EQ(frame.error().where, path);
}

TEST(V4l2Backend, OpeningANonV4l2DeviceFailsQueryCapNamingThePath) {
  if (!HaveV4l2Backend()) GTEST_SKIP() << "built without V4L2";
  // /dev/null opens read-write but answers ENOTTY to VIDIOC_QUERYCAP.
  auto cam = MakeV4l2Camera("/dev/null");
  Status s = cam->Open();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().where, "/dev/null");
  EXPECT_NE(s.error().message.find("VIDIOC_QUERYCAP"), std::string::npos) << s.error().message;
}

TEST(V4l2Backend, ListingSucceedsAndOnlyReportsCaptureNodes) {
  auto r = ListV4l2Cameras();
  if (!HaveV4l2Backend()) {
    EXPECT_FALSE(r.ok());
    return;
  }
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  for (const CameraInfo& info : *r) EXPECT_EQ(info.id.rfind("/dev/video", 0), 0u) << info.id;
}

// prefer_raw puts raw Bayer first, deepest first (16-bit before 8-bit, more photometric
// resolution); without it the processed formats lead and raw is the last resort.
TEST(V4l2Formats, PreferenceOrderFollowsPreferRaw) {
  const auto raw_first = v4l2::PreferenceOrder(true);
  ASSERT_EQ(raw_first.size(), 19u);  // 4 layouts x 4 depths + RGB24, BGR24, YUYV
  EXPECT_EQ(raw_first.front()->kind, v4l2::FormatKind::kBayer);
  EXPECT_EQ(raw_first.front()->bits, 16);
  EXPECT_EQ(raw_first[15]->bits, 8);
  EXPECT_EQ(raw_first.back()->fourcc, static_cast<uint32_t>(V4L2_PIX_FMT_YUYV));
  const auto processed_first = v4l2::PreferenceOrder(false);
  EXPECT_EQ(processed_first.front()->fourcc, static_cast<uint32_t>(V4L2_PIX_FMT_RGB24));
  EXPECT_EQ(processed_first[2]->fourcc, static_cast<uint32_t>(V4L2_PIX_FMT_YUYV));
  EXPECT_EQ(processed_first[3]->kind, v4l2::FormatKind::kBayer);
  // Readable formats are found by fourcc with their layout; packed 10-bit and MJPEG are not.
  const v4l2::PixelFormat* gb12 = v4l2::FindPixelFormat(V4L2_PIX_FMT_SGBRG12);
  ASSERT_NE(gb12, nullptr);
  EXPECT_EQ(gb12->bayer, BayerOrder::kGbrg);
  EXPECT_STREQ(gb12->name, "SGBRG12");
  EXPECT_EQ(v4l2::FindPixelFormat(V4L2_PIX_FMT_SRGGB10P), nullptr);
  EXPECT_EQ(v4l2::FindPixelFormat(V4L2_PIX_FMT_MJPEG), nullptr);
  EXPECT_EQ(v4l2::FourccName(V4L2_PIX_FMT_MJPEG), "MJPG");
}

TEST(V4l2Formats, ConversionErrorsNameTheDeviceAndFormat) {
  const std::vector<uint8_t> bytes(10, 0);  // far too short for 4x4 RGB24
  auto r = v4l2::ConvertFrame(*v4l2::FindPixelFormat(V4L2_PIX_FMT_RGB24), bytes, 4, 4, 12,
                              "/dev/video7");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().where, "/dev/video7");
  EXPECT_NE(r.error().message.find("RGB3 frame"), std::string::npos) << r.error().message;
}

imaging::Stack ThreeFrameStack() {
  imaging::Stack s;
  for (int i = 0; i < 3; ++i) {
    imaging::Frame f;
    f.image = imaging::ImageU16(4, 3, 3);
    // Each sample encodes (frame, x, y, c), so a reordered or shuffled frame is caught.
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 4; ++x)
        for (int c = 0; c < 3; ++c)
          f.image.at(x, y, c) = static_cast<uint16_t>(10000 * i + 1000 * c + 10 * y + x);
    f.lamp.name = "L" + std::to_string(i + 1);
    const double az = i * M_PI / 2, zen = M_PI / 4;
    f.lamp.direction = {std::sin(zen) * std::cos(az), std::sin(zen) * std::sin(az), std::cos(zen)};
    s.frames.push_back(std::move(f));
  }
  return s;
}

TEST(SimCamera, ReturnsFramesInOrderThenErrorsAfterTheLast) {
  imaging::testing_util::TempDir dir("capture_sim");
  const imaging::Stack stack = ThreeFrameStack();
  ASSERT_TRUE(imaging::WriteStack(stack, dir.path()).ok());

  auto cam = MakeSimCamera(dir.path());
  ASSERT_FALSE(cam->CaptureFrame(0).ok()) << "capture before Open must fail";
  ASSERT_TRUE(cam->Open().ok());
  auto info = cam->Describe();
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->backend, "sim");
  EXPECT_EQ(info->sensor_width_px, 4);
  EXPECT_EQ(info->sensor_height_px, 3);
  for (size_t i = 0; i < 3; ++i) {
    auto frame = cam->CaptureFrame(100);
    ASSERT_TRUE(frame.ok()) << frame.error().ToString();
    ASSERT_TRUE(frame->SameShape(stack.frames[i].image));
    // 16-bit PNG round trip is lossless: exact equality.
    for (size_t k = 0; k < frame->sample_count(); ++k)
      ASSERT_EQ(frame->data()[k], stack.frames[i].image.data()[k]) << "frame " << i << " sample " << k;
  }
  auto after = cam->CaptureFrame(100);
  ASSERT_FALSE(after.ok());
  EXPECT_EQ(after.error().code, ErrorCode::kOutOfRange);
  EXPECT_EQ(after.error().where, dir.path().string());
  EXPECT_NE(after.error().message.find("no frame 4"), std::string::npos) << after.error().message;

  // Close and reopen replays from the first frame.
  cam->Close();
  ASSERT_TRUE(cam->Open().ok());
  auto first = cam->CaptureFrame(100);
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(first->at(0, 0, 0), 0);
}

TEST(SimCamera, MissingStackDirectoryNamesThePath) {
  imaging::testing_util::TempDir dir("capture_sim_missing");
  const auto missing = dir.path() / "nope";
  auto cam = MakeSimCamera(missing);
  Status s = cam->Open();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().ToString().find("nope"), std::string::npos) << s.error().ToString();
  auto listed = ListSimCameras(missing);
  ASSERT_FALSE(listed.ok());
  EXPECT_EQ(listed.error().code, ErrorCode::kNotFound);
}

}  // namespace
}  // namespace impasto::capture
