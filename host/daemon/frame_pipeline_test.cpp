// FramePipeline against the after-the-last-frame path it replaces (job_process.cpp's
// BuildStack: ApplyBundle over the whole stack, then the capture's dark), on a simulated
// stack: the stacks must be equal byte for byte and the estimator's archives bit for bit.
#include "daemon/frame_pipeline.h"

#include <cstdlib>
#include <cstring>

#include <gtest/gtest.h>

#include "common/elapsed.h"
#include "estimator/estimator.h"
#include "sim/simulate.h"

namespace impasto::daemon {
namespace {

imaging::ImageF ToFloat(const imaging::ImageU16& im) {
  imaging::ImageF f(im.width(), im.height(), im.channels());
  for (size_t i = 0; i < im.sample_count(); ++i) f.data()[i] = im.data()[i];
  return f;
}

// The calibration a booth would hold for this simulated rig: its lamps, its white boards
// dark-subtracted (as `calibrate white` stores them), its dark frame and levels.
calib::Bundle BundleFrom(const imaging::Stack& st) {
  calib::Bundle b;
  b.version_id = "test0123456789ab";
  const imaging::ImageF dark = ToFloat(*st.dark);
  for (size_t i = 0; i < st.frames.size(); ++i) {
    calib::BundleLamp l;
    l.name = st.frames[i].lamp.name;
    l.direction = st.frames[i].lamp.direction;
    l.position_mm = st.frames[i].lamp.position_mm;
    b.lamps.push_back(l);
    imaging::ImageF w = ToFloat(st.white[i]);
    for (size_t k = 0; k < w.sample_count(); ++k) w.data()[k] -= dark.data()[k];
    b.white.push_back(std::move(w));
  }
  b.dark = dark;
  b.white_level = st.white_level;
  b.black_level = st.black_level;
  b.white_reflectance = st.white_reflectance;
  b.camera = st.camera;
  b.illuminant = st.illuminant;
  b.illuminant_name = st.illuminant_name;
  b.pixel_pitch_mm = st.pixel_pitch_mm;
  b.camera_distance_mm = st.camera_distance_mm;
  return b;
}

// The path before the pipeline (job_process.cpp's BuildStack), kept here as the oracle.
imaging::Stack BatchStack(const calib::Bundle& bundle, const std::vector<CapturedFrame>& frames,
                          const imaging::ImageU16& dark) {
  imaging::Stack stack;
  stack.source = "impastod job t";
  stack.format = "impasto-daemon";
  stack.encoding = imaging::Encoding::kLinear;
  for (size_t i = 0; i < frames.size(); ++i) {
    imaging::Frame f;
    f.file = "frame " + std::to_string(i + 1) + " (lamp " + frames[i].lamp + ")";
    f.lamp.name = frames[i].lamp;
    f.image = frames[i].image;
    stack.frames.push_back(std::move(f));
  }
  const Status s = calib::ApplyBundle(bundle, &stack);
  EXPECT_TRUE(s.ok()) << s.error().ToString();
  stack.dark = dark;
  return stack;
}

bool SameBytes(const imaging::ImageU16& a, const imaging::ImageU16& b) {
  return a.SameShape(b) && std::memcmp(a.data(), b.data(), a.sample_count() * sizeof(uint16_t)) == 0;
}
bool SameBytes(const imaging::ImageF& a, const imaging::ImageF& b) {
  return a.SameShape(b) && std::memcmp(a.data(), b.data(), a.sample_count() * sizeof(float)) == 0;
}

void ExpectSameStack(const imaging::Stack& a, const imaging::Stack& b) {
  EXPECT_EQ(a.source, b.source);
  EXPECT_EQ(a.format, b.format);
  ASSERT_EQ(a.frames.size(), b.frames.size());
  ASSERT_EQ(a.white.size(), b.white.size());
  for (size_t i = 0; i < a.frames.size(); ++i) {
    SCOPED_TRACE(a.frames[i].file);
    EXPECT_EQ(a.frames[i].file, b.frames[i].file);
    EXPECT_EQ(a.frames[i].lamp.name, b.frames[i].lamp.name);
    EXPECT_EQ(a.frames[i].lamp.direction, b.frames[i].lamp.direction);
    EXPECT_EQ(a.frames[i].lamp.position_mm, b.frames[i].lamp.position_mm);
    EXPECT_TRUE(SameBytes(a.frames[i].image, b.frames[i].image));
    if (!a.white.empty()) {
      EXPECT_TRUE(SameBytes(a.white[i], b.white[i]));
    }
  }
  ASSERT_TRUE(a.dark && b.dark);
  EXPECT_TRUE(SameBytes(*a.dark, *b.dark));
  EXPECT_EQ(a.white_level, b.white_level);
  EXPECT_EQ(a.black_level, b.black_level);
  EXPECT_EQ(a.white_reflectance, b.white_reflectance);
  EXPECT_EQ(a.pixel_pitch_mm, b.pixel_pitch_mm);
  EXPECT_EQ(a.camera_distance_mm, b.camera_distance_mm);
  ASSERT_TRUE(a.illuminant && b.illuminant);
  EXPECT_EQ(a.illuminant->values(), b.illuminant->values());
  ASSERT_TRUE(a.camera && b.camera);
  EXPECT_EQ(a.camera->name, b.camera->name);
}

class FramePipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim::SceneConfig c;
    c.width = 96;
    c.height = 72;
    c.seed = 1;  // the default "realistic" noise: clipped and shadowed samples occur
    auto s = sim::Simulate(c);
    ASSERT_TRUE(s.ok()) << s.error().ToString();
    sim_ = new imaging::Stack(std::move(s->stack));
  }
  static void TearDownTestSuite() { delete sim_; }

  void SetUp() override {
    ASSERT_NE(sim_, nullptr);
    bundle_ = BundleFrom(*sim_);
    for (size_t k = 0; k < bundle_.lamps.size(); ++k) lamps_.push_back(static_cast<int>(k));
    for (const auto& f : sim_->frames) frames_.push_back({f.lamp.name, static_cast<int>(frames_.size()), f.image});
  }

  Result<imaging::Stack> Pipelined(const std::vector<size_t>& order) {
    FramePipeline p(bundle_, lamps_, "impastod job t");
    for (size_t i : order) {
      CapturedFrame f = frames_[i];
      const Status s = p.Take(static_cast<int>(i), f);
      if (!s.ok()) return s.error();
      EXPECT_TRUE(f.image.empty()) << "the image moves into the pipeline";
    }
    return p.Finish(*sim_->dark);
  }

  static imaging::Stack* sim_;
  calib::Bundle bundle_;
  std::vector<int> lamps_;
  std::vector<CapturedFrame> frames_;
};
imaging::Stack* FramePipelineTest::sim_ = nullptr;

TEST_F(FramePipelineTest, StackAndArchiveEqualTheAfterTheLastFramePathBitForBit) {
  auto piped = Pipelined({0, 1, 2, 3, 4, 5, 6, 7, 8});
  ASSERT_TRUE(piped.ok()) << piped.error().ToString();
  const imaging::Stack batch = BatchStack(bundle_, frames_, *sim_->dark);
  ExpectSameStack(*piped, batch);
  // Same inputs, so the estimator must give the same bits (exact compare, no tolerance).
  estimator::EstimatorOptions o;
  o.threads = 2;
  auto a = estimator::Estimate(*piped, o);
  auto b = estimator::Estimate(batch, o);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_TRUE(SameBytes(a->archive.normal_x, b->archive.normal_x));
  EXPECT_TRUE(SameBytes(a->archive.normal_y, b->archive.normal_y));
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(SameBytes(a->archive.coefficients[k], b->archive.coefficients[k]));
  EXPECT_TRUE(SameBytes(a->archive.confidence, b->archive.confidence));
  EXPECT_EQ(a->archive.specular.present, b->archive.specular.present);
  EXPECT_EQ(a->archive.specular.gamma_rad, b->archive.specular.gamma_rad);
  EXPECT_EQ(a->archive.specular.beta, b->archive.specular.beta);
}

TEST_F(FramePipelineTest, FramesInAnyOrderGiveTheSameStack) {
  auto piped = Pipelined({8, 3, 0, 7, 1, 6, 2, 5, 4});
  ASSERT_TRUE(piped.ok()) << piped.error().ToString();
  ExpectSameStack(*piped, BatchStack(bundle_, frames_, *sim_->dark));
}

TEST_F(FramePipelineTest, RetakenFrameReplacesTheEarlierOne) {
  FramePipeline p(bundle_, lamps_, "impastod job t");
  for (size_t i = 0; i < frames_.size(); ++i) {
    CapturedFrame f = frames_[i];
    if (i == 4) {
      // First a frame taken with the lamp dark (what an MCU reset mid-exposure gives)...
      CapturedFrame spoiled{f.lamp, f.rig_lamp, *sim_->dark};
      ASSERT_TRUE(p.Take(4, spoiled).ok());
    }
    ASSERT_TRUE(p.Take(static_cast<int>(i), f).ok());  // ...then the retake
  }
  auto piped = p.Finish(*sim_->dark);
  ASSERT_TRUE(piped.ok()) << piped.error().ToString();
  ExpectSameStack(*piped, BatchStack(bundle_, frames_, *sim_->dark));
}

TEST_F(FramePipelineTest, RefusesWhatIsNotTheJobsFrameNamingIt) {
  FramePipeline p(bundle_, lamps_, "impastod job t");
  CapturedFrame f = frames_[2];
  Status s = p.Take(9, f);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("outside the job's 9 lamps"), std::string::npos) << s.error().message;
  EXPECT_FALSE(p.Take(-1, f).ok());
  s = p.Take(3, f);  // lamp 3's frame is not lamp 4's
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("frame 4 (lamp " + frames_[3].lamp + ")"), std::string::npos)
      << s.error().message;
  EXPECT_FALSE(f.image.empty()) << "a refused frame is left with the caller";
}

TEST_F(FramePipelineTest, FinishNamesTheFramesNeverTakenAndRefusesLateOnes) {
  FramePipeline p(bundle_, lamps_, "impastod job t");
  for (size_t i = 0; i < frames_.size(); ++i) {
    if (i == 2 || i == 6) continue;
    CapturedFrame f = frames_[i];
    ASSERT_TRUE(p.Take(static_cast<int>(i), f).ok());
  }
  auto r = p.Finish(*sim_->dark);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().message, "frames never taken: frame 3 (lamp " + frames_[2].lamp + "), frame 7 (lamp " +
                                   frames_[6].lamp + ")");
  EXPECT_EQ(r.error().where, "impastod job t");
  CapturedFrame late = frames_[2];
  EXPECT_FALSE(p.Take(2, late).ok());
  EXPECT_FALSE(p.Finish(*sim_->dark).ok());
}

TEST_F(FramePipelineTest, AFrameOfAnotherSizeFailsNamingIt) {
  FramePipeline p(bundle_, lamps_, "impastod job t");
  for (size_t i = 0; i < frames_.size(); ++i) {
    CapturedFrame f = frames_[i];
    if (i == 5) f.image = imaging::ImageU16(48, 36, 3, 100);
    ASSERT_TRUE(p.Take(static_cast<int>(i), f).ok());
  }
  auto r = p.Finish(*sim_->dark);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().where, "impastod job t: frame 6 (lamp " + frames_[5].lamp + ")");
  EXPECT_NE(r.error().message.find("48x36"), std::string::npos) << r.error().message;
}

TEST_F(FramePipelineTest, BundleWithoutWhiteBoardsGivesApplyBundlesStackToo) {
  bundle_.white.clear();  // a bundle made without `calibrate white`: no board, nothing per lamp
  auto r = calib::StackWhiteFrame(bundle_, 0);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("no white frame for lamp index 0"), std::string::npos) << r.error().message;
  auto piped = Pipelined({0, 1, 2, 3, 4, 5, 6, 7, 8});
  ASSERT_TRUE(piped.ok()) << piped.error().ToString();
  const imaging::Stack batch = BatchStack(bundle_, frames_, *sim_->dark);
  EXPECT_TRUE(piped->white.empty());
  ExpectSameStack(*piped, batch);
}

// Measurement, not a check (run with --gtest_also_run_disabled_tests; IMPASTO_PIPELINE_MP sets
// the size, default 24): the stack's preparation after the last frame, the whole ApplyBundle
// (before) against Finish once every lamp was prepared as it arrived (after).
TEST(FramePipelineBench, DISABLED_StackAfterTheLastFrame) {
  const char* env = std::getenv("IMPASTO_PIPELINE_MP");
  const double mp = env ? std::atof(env) : 24.0;
  const int w = static_cast<int>(std::sqrt(mp * 1e6 * 1.5)), h = static_cast<int>(w / 1.5);
  calib::Bundle b;
  b.version_id = "bench";
  b.dark = imaging::ImageF(w, h, 3, 256.0f);
  std::vector<CapturedFrame> frames;
  std::vector<int> lamps;
  for (int k = 0; k < 9; ++k) {
    calib::BundleLamp l;
    l.name = "L" + std::to_string(k);
    b.lamps.push_back(l);
    b.white.emplace_back(w, h, 3, 9000.0f + k);
    frames.push_back({l.name, k, imaging::ImageU16(w, h, 3, static_cast<uint16_t>(3000 + k))});
    lamps.push_back(k);
  }
  const imaging::ImageU16 dark(w, h, 3, 256);
  auto t0 = SteadyClock::now();
  {
    imaging::Stack st = BatchStack(b, frames, dark);
  }
  const double batch_ms = MsSince(t0);
  FramePipeline p(b, lamps, "impastod job t");
  for (int k = 0; k < 9; ++k) {
    ASSERT_TRUE(p.Take(k, frames[static_cast<size_t>(k)]).ok());
  }
  // On the booth each lamp is prepared during the next lamp's step; here the worker is given
  // the time it needs (reported as per lamp) before the last frame's Finish.
  while (p.frames_prepared() < 9) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  t0 = SteadyClock::now();
  auto st = p.Finish(dark);
  const double finish_ms = MsSince(t0);
  ASSERT_TRUE(st.ok()) << st.error().ToString();
  std::printf("%dx%d (%.1f MP): ApplyBundle after the last frame %.0f ms; with the pipeline %.0f ms "
              "(worker %.0f ms over the lamps, %.0f ms per lamp)\n",
              w, h, w * h / 1e6, batch_ms, finish_ms, p.prepare_ms(), p.prepare_ms() / 9.0);
}

}  // namespace
}  // namespace impasto::daemon
