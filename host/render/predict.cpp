#include "render/predict.h"

#include <algorithm>
#include <cmath>

#include <OpenImageIO/imageio.h>

#include "common/atomic_file.h"
#include "imaging/image_io.h"
#include "render/render.h"
#include "spectral/colour.h"

namespace impasto::render {

namespace fs = std::filesystem;

namespace {

// The booth camera: orthographic, or a pinhole on the axis at distance d whose frame spans
// the canvas pixel for pixel (tan(fov/2) = half the larger canvas side / d).
View StackView(const imaging::Stack& stack, double width_mm, double height_mm) {
  View v;
  if (stack.camera_distance_mm <= 0.0) return v;
  v.orthographic = false;
  v.azimuth_deg = 0.0;
  v.elevation_deg = 90.0;
  v.distance_mm = stack.camera_distance_mm;
  v.fov_deg = 2.0 * std::atan(0.5 * std::max(width_mm, height_mm) / v.distance_mm) * 180.0 / M_PI;
  return v;
}

}  // namespace

Result<imaging::ImageU16> PredictFrame(const archive::Archive& archive,
                                       const imaging::Stack& stack, size_t index) {
  if (index >= stack.frames.size()) {
    return MakeError(ErrorCode::kOutOfRange, "no such frame", "frame " + std::to_string(index + 1));
  }
  const imaging::Frame& frame = stack.frames[index];
  const std::string where = "frame " + std::to_string(index + 1) + " (" + frame.file + ")";
  if (frame.image.width() != archive.width() || frame.image.height() != archive.height()) {
    return MakeError(ErrorCode::kInvalidArgument, "archive and stack differ in size", where);
  }
  IMPASTO_ASSIGN_OR_RETURN(const Canvas canvas, Canvas::FromArchive(archive));
  spectral::CameraSensitivities camera;
  if (stack.camera) {
    camera = *stack.camera;
  } else {
    // The estimator records the camera name, with a note in parentheses when it was assumed
    // ("Canon EOS 5D Mark II (assumed ...)"): the name is what precedes the note.
    std::string name = archive.camera.substr(0, archive.camera.find(" ("));
    if (name.empty()) name = std::string(spectral::kDefaultCamera);
    IMPASTO_ASSIGN_OR_RETURN(camera, spectral::LoadCamera(name));
  }
  Light light;
  light.spd = archive.capture_illuminant_spd;
  light.spd_name = archive.capture_illuminant;
  light.direction = frame.lamp.direction.normalized();
  if (frame.lamp.position_mm) {
    light.kind = LightKind::kPoint;
    light.position_mm = *frame.lamp.position_mm;
  }
  IMPASTO_RETURN_IF_ERROR(ValidateSpd(light.spd, "archive capture illuminant"));
  Lighting lighting;
  lighting.lights.push_back(light);
  const int w = archive.width(), h = archive.height();
  IMPASTO_ASSIGN_OR_RETURN(
      const Camera cam,
      Camera::Create(StackView(stack, canvas.width_mm(), canvas.height_mm()), canvas.width_mm(),
                     canvas.height_mm(), w, h));
  IMPASTO_ASSIGN_OR_RETURN(const imaging::ImageF rho,
                           Render(canvas, MaterialFromArchive(archive), lighting, cam,
                                  CameraResponse(camera), {}));
  const bool has_white = stack.white.size() == stack.frames.size();
  const int channels = frame.image.channels();
  imaging::ImageU16 out(w, h, channels);
  const double top = std::min(65535.0, stack.white_level);
  // Without white frames the estimator's flat-field divides codes by the lamp's
  // rgb_intensity and by the sensor's range (estimator/flatfield.cpp), so ρ′ is a fraction
  // of full scale; undo exactly that.
  const double range = stack.white_level - stack.black_level;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector3d p = canvas.PointAt((x + 0.5) / w, (y + 0.5) / h);
      Eigen::Vector3d l;
      double falloff = 1.0;
      LightAt(light, p, &l, &falloff);
      for (int c = 0; c < channels; ++c) {
        const int rc = channels == 3 ? c : 1;  // a 1-channel stack: the G channel (§3.1)
        const double rho_c = rho.at(x, y, rc);
        const double dark = stack.dark ? stack.dark->at(x, y, stack.dark->channels() == 3 ? c : 0)
                                       : stack.black_level;
        double code = 0.0;
        if (has_white) {
          const double board = stack.white[index].at(x, y, c) - dark;
          code = dark + rho_c / falloff * board / (stack.white_reflectance * std::max(l.z(), 1e-3));
        } else {
          code = stack.black_level +
                 rho_c * frame.lamp.rgb_intensity[static_cast<size_t>(rc)] * range;
        }
        out.at(x, y, c) = static_cast<uint16_t>(std::lround(std::clamp(code, 0.0, top)));
      }
    }
  }
  return out;
}

std::vector<uint8_t> EncodeSrgb8(const imaging::ImageU16& linear) {
  std::vector<uint8_t> bytes(linear.sample_count());
  // 65536-entry table: the exact sRGB encoding of every 16-bit code (IEC 61966-2-1 §5.3).
  static const std::vector<uint8_t> table = [] {
    std::vector<uint8_t> t(65536);
    for (int v = 0; v < 65536; ++v) {
      t[static_cast<size_t>(v)] =
          static_cast<uint8_t>(std::lround(255.0 * spectral::SrgbEncode(v / 65535.0)));
    }
    return t;
  }();
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = table[linear.data()[i]];
  return bytes;
}

Status WritePredictedFrame(const imaging::ImageU16& frame, const imaging::Stack& stack,
                           size_t index, const fs::path& dir) {
  const fs::path target = dir / fs::path(stack.frames.at(index).file).filename();
  if (stack.encoding == imaging::Encoding::kLinear) {
    return imaging::WriteImage(frame, target, {16, imaging::ColorTag::kLinear});
  }
  // sRGB stacks (RTI JPEGs): re-encode at the same exposure, as the capture was stored.
  const std::vector<uint8_t> bytes = EncodeSrgb8(frame);
  AtomicOutput atomic(target);
  auto out = OIIO::ImageOutput::create(atomic.temp_path().string());
  if (!out) return MakeError(ErrorCode::kUnsupported, "no writer: " + OIIO::geterror(), target.string());
  OIIO::ImageSpec spec(frame.width(), frame.height(), frame.channels(), OIIO::TypeDesc::UINT8);
  spec.attribute("oiio:ColorSpace", "sRGB");
  spec.attribute("Compression", "jpeg:95");
  spec.attribute("ImageDescription", "impasto predict: held-out light");
  if (!out->open(atomic.temp_path().string(), spec) ||
      !out->write_image(OIIO::TypeDesc::UINT8, bytes.data()) || !out->close()) {
    return MakeError(ErrorCode::kIo, "write failed: " + out->geterror(), target.string());
  }
  return atomic.Commit();
}

}  // namespace impasto::render
