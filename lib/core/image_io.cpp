#include "gsscale/image.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <set>

#include "core/image_decode.h"
#include "core/image_files.h"
#include "gsscale/errors.h"

namespace gss {

bool has_image_extension(const std::string& path) {
  static const std::set<std::string> kExt = {".jpg", ".jpeg", ".png", ".exr", ".tif", ".tiff", ".bmp",
                                             ".webp", ".hdr", ".tga", ".jp2", ".pfm", ".ppm", ".pgm"};
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return kExt.count(ext) > 0;
}

Image read_image(const std::string& path) {
  check_image_headers(path);
  auto in = OIIO::ImageInput::open(path);
  if (!in) {
    throw InputError("image '" + path + "': cannot open: " + OIIO::geterror());
  }
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0) {
    throw InputError("image '" + path + "': empty or invalid dimensions");
  }
  Image img;
  img.width = spec.width;
  img.height = spec.height;
  img.channels = spec.nchannels;
  img.pixels.resize(static_cast<size_t>(img.width) * img.height * img.channels);
  // read_image converts to float and normalizes integer formats to 0..1.
  if (!in->read_image(0, 0, 0, img.channels, OIIO::TypeDesc::FLOAT, img.pixels.data())) {
    std::string err = in->geterror();
    throw InputError("image '" + path + "': read failed: " + err);
  }
  in->close();
  return img;
}

void write_image(const std::string& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0 || image.channels <= 0 ||
      image.pixels.size() != static_cast<size_t>(image.width) * image.height * image.channels) {
    throw Error("image '" + path + "': pixel buffer does not match " + std::to_string(image.width) + "x" +
                std::to_string(image.height) + "x" + std::to_string(image.channels));
  }
  const std::filesystem::path target(path);
  std::string ext = target.extension().string();
  if (ext.empty()) throw Error("image '" + path + "': no file extension to choose a format from");
  // Same folder (rename stays on one filesystem) and same extension (OIIO picks the format by it).
  const std::filesystem::path tmp =
      target.parent_path() / ("." + target.stem().string() + ".tmp" + ext);

  std::string lower = ext;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  const bool float_format = lower == ".exr" || lower == ".hdr" || lower == ".pfm";
  const bool sixteen_bit = lower == ".tif" || lower == ".tiff";

  // Clamp (NaN -> 0) and quantize here rather than in the plugin, so the rounding is ours and exact:
  // round-to-nearest, 0.5/255 goes up.
  const size_t count = image.pixels.size();
  auto clamp01 = [](float v) { return v > 0.0f ? (v < 1.0f ? v : 1.0f) : 0.0f; };
  std::vector<float> as_float;
  std::vector<uint16_t> as_u16;
  std::vector<uint8_t> as_u8;
  OIIO::TypeDesc file_type;
  const void* data = nullptr;
  if (float_format) {
    as_float.resize(count);
    for (size_t i = 0; i < count; ++i) as_float[i] = clamp01(image.pixels[i]);
    file_type = OIIO::TypeDesc::FLOAT;
    data = as_float.data();
  } else if (sixteen_bit) {
    as_u16.resize(count);
    for (size_t i = 0; i < count; ++i) as_u16[i] = static_cast<uint16_t>(clamp01(image.pixels[i]) * 65535.0f + 0.5f);
    file_type = OIIO::TypeDesc::UINT16;
    data = as_u16.data();
  } else {
    as_u8.resize(count);
    for (size_t i = 0; i < count; ++i) as_u8[i] = static_cast<uint8_t>(clamp01(image.pixels[i]) * 255.0f + 0.5f);
    file_type = OIIO::TypeDesc::UINT8;
    data = as_u8.data();
  }

  auto out = OIIO::ImageOutput::create(tmp.string());
  if (!out) throw Error("image '" + path + "': no writer for extension '" + ext + "': " + OIIO::geterror());
  OIIO::ImageSpec spec(image.width, image.height, image.channels, file_type);
  bool ok = out->open(tmp.string(), spec) && out->write_image(file_type, data) && out->close();
  if (!ok) {
    const std::string err = out->geterror();
    out.reset();
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw Error("image '" + path + "': write failed: " + err);
  }
  out.reset();
  std::error_code ec;
  std::filesystem::rename(tmp, target, ec);
  if (ec) {
    std::error_code ec2;
    std::filesystem::remove(tmp, ec2);
    throw Error("image '" + path + "': rename from '" + tmp.string() + "' failed: " + ec.message());
  }
}

}  // namespace gss
