// Reduced copies (train/reduced_images.h).
#include "train/reduced_images.h"

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>

#include "core/bytes.h"
#include "core/env.h"
#include "core/image_decode.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

// True when the nearest existing folder at or above `dir` grants nobody write permission: read-only by
// its owner's intent, which root (who may write anyway) respects too, so a shared data folder is left alone.
bool marked_read_only(const fs::path& dir) {
  std::error_code ec;
  fs::path p = fs::absolute(dir, ec);
  while (!p.empty() && !fs::exists(p, ec)) {
    if (p == p.parent_path()) return false;
    p = p.parent_path();
  }
  const fs::perms write = fs::perms::owner_write | fs::perms::group_write | fs::perms::others_write;
  return !p.empty() && (fs::status(p, ec).permissions() & write) == fs::perms::none;
}

// True if files can be created in `dir` (creating it if needed) and it is not marked read-only. Tried
// with a real file rather than permission bits, which do not tell the truth on read-only mounts.
bool writable_dir(const fs::path& dir) {
  if (marked_read_only(dir)) return false;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir, ec)) return false;
  const fs::path probe = dir / (".gsscale_probe_" + std::to_string(::getpid()));
  {
    std::ofstream f(probe);
    if (!f || !(f << "x") || !(f.flush())) return false;
  }
  fs::remove(probe, ec);
  return true;
}

fs::path user_cache_root() {
  const fs::path user = user_cache_dir();
  return user.empty() ? fs::temp_directory_path() : user;
}

}  // namespace

int reduced_size(int full, int factor) {
  return std::max(1, (full + factor / 2) / factor);
}

std::string reduced_images_folder(const std::string& dataset_dir, const std::string& reduced_root,
                                  const std::vector<std::string>& names, const std::string& cache_key) {
  const fs::path root(reduced_root);
  bool in_place = true;
  std::set<fs::path> probed;
  for (const std::string& n : names) {
    const fs::path name(n);
    const fs::path folder = name.has_parent_path() ? root / *name.begin() : root;
    if (probed.insert(folder).second) in_place = in_place && writable_dir(folder);
  }
  if (in_place) return root.string();
  // A stable name for the per-capture cache folder.
  const fs::path target = user_cache_root() / "gsscale" / "images" / hex64(fnv1a(cache_key));
  if (!writable_dir(target)) {
    throw InputError("dataset '" + dataset_dir + "': cannot write reduced images to '" + root.string() + "' nor to '" +
                     target.string() + "'");
  }
  return target.string();
}

void remove_if_not_sized(const std::string& path, int w, int h) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) return;
  bool ok = false;
  try {
    const auto [fw, fh] = image_file_size(path);
    ok = fw == w && fh == h;
  } catch (const InputError&) {
  }
  if (!ok) fs::remove(path, ec);
}

void make_reduced_copy(const std::string& src, const std::string& dst, int w, int h) {
  if (has_jpeg_extension(src)) check_jpeg_complete(src);
  Image full = read_image(src);
  Image small = resize_area(full, w, h);
  std::error_code ec;
  fs::create_directories(fs::path(dst).parent_path(), ec);
  write_image(dst, small);
}

}  // namespace gss
