// The checks every capture reader shares.
#include "train/capture_source.h"

#include <filesystem>
#include <sstream>

#include "gsscale/errors.h"

namespace gss {

namespace fs = std::filesystem;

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
