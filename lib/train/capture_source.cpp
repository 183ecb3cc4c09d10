// The checks every capture reader shares.
#include "train/capture_source.h"

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <sstream>

#include "gsscale/errors.h"

namespace gss {

namespace fs = std::filesystem;

std::pair<int, int> image_file_size(const std::string& path) {
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw InputError("image '" + path + "': cannot open: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  const std::pair<int, int> wh{spec.width, spec.height};
  in->close();
  if (wh.first <= 0 || wh.second <= 0) throw InputError("image '" + path + "': empty or invalid dimensions");
  return wh;
}

void check_images_present(const std::string& dir, const SourceCapture& capture, int downscale) {
  std::vector<std::string> missing;
  std::error_code ec;
  for (const SourceFrame& f : capture.frames) {
    const bool full = fs::is_regular_file(f.path, ec);
    const bool small = downscale > 1 && fs::is_regular_file(fs::path(capture.reduced_root) / f.reduced_name, ec);
    if (!full && !small) missing.push_back(f.name);
  }
  if (missing.empty()) return;
  std::ostringstream msg;
  msg << "dataset '" << dir << "': " << missing.size() << " of " << capture.frames.size() << " images "
      << capture.listed_by << " are missing from '" << capture.image_root << "': ";
  for (size_t i = 0; i < missing.size() && i < 10; ++i) msg << (i ? ", " : "") << missing[i];
  if (missing.size() > 10) msg << " and " << (missing.size() - 10) << " more";
  throw InputError(msg.str());
}

}  // namespace gss
