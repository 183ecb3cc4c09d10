// COLMAP captures as dataset frames: the model (sparse/0, sparse or the folder itself), images/ (or
// options.images_dir) and images_N/ beside it for reduced copies. Distorted cameras are refused, or with
// options.undistort replaced by the pinhole camera COLMAP's image_undistorter would choose.
#include <filesystem>
#include <map>
#include <set>

#include "core/colmap.h"
#include "core/image_files.h"
#include "core/lens.h"
#include "core/log.h"
#include "gsscale/errors.h"
#include "train/capture_source.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

// Image files under `scan` that the model does not list. COLMAP often fails to register some frames;
// training on the rest is the norm, so they are only counted (and reported in one line).
size_t count_unregistered(const ColmapModel& model, const fs::path& scan) {
  std::set<std::string> listed;
  for (const ColmapImage& im : model.images) listed.insert(fs::path(im.name).lexically_normal().generic_string());
  std::error_code ec;
  size_t extra = 0;
  for (fs::recursive_directory_iterator it(scan, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec) || !has_image_extension(it->path().string())) continue;
    if (it->path().filename().string().rfind('.', 0) == 0) continue;  // hidden / our temp files
    const std::string rel = it->path().lexically_relative(scan).generic_string();
    if (!listed.count(rel)) ++extra;
  }
  return extra;
}

}  // namespace

SourceCapture read_colmap_source(const std::string& dir, const DatasetOptions& options) {
  SourceCapture cap;
  cap.format = CaptureFormat::colmap;
  cap.listed_by = "in the model";
  const fs::path images_dir = options.images_dir.empty() ? fs::path(dir) / "images" : fs::path(options.images_dir);
  cap.image_root = images_dir.string();
  const ColmapModel model = read_colmap_model(dir);
  const int N = options.downscale;

  // Reduced images: images_N beside the full-resolution folder.
  fs::path reduced_dir;
  bool have_reduced_dir = false;
  std::error_code ec;
  if (N > 1) {
    fs::path base = images_dir;
    if (!base.has_filename()) base = base.parent_path();  // "images/" -> "images"
    reduced_dir = base.parent_path() / (base.filename().string() + "_" + std::to_string(N));
    have_reduced_dir = fs::is_directory(reduced_dir, ec);
  }
  cap.reduced_root = reduced_dir.string();
  cap.cache_key = fs::weakly_canonical(images_dir, ec).string() + "#" + std::to_string(N);
  if (!fs::is_directory(images_dir, ec) && !have_reduced_dir) {
    throw InputError("dataset '" + dir + "': image folder '" + images_dir.string() + "' does not exist");
  }
  for (const ColmapImage& im : model.images) {
    SourceFrame f;
    f.name = im.name;
    f.path = (images_dir / im.name).string();
    f.reduced_name = im.name;
    f.camera_origin = model.cameras_file;
    cap.frames.push_back(std::move(f));
  }
  check_images_present(dir, cap, N);

  const fs::path scan = fs::is_directory(images_dir, ec) ? images_dir : reduced_dir;
  cap.unregistered = count_unregistered(model, scan);
  if (cap.unregistered > 0) {
    log(LogLevel::warning, std::to_string(cap.unregistered) + " image(s) in '" + scan.string() +
                               "' are not in the COLMAP model (unregistered frames); ignoring them");
  }

  // Distorted cameras, when asked to undistort: the pose reader sees their pinhole replacement.
  std::map<uint32_t, std::shared_ptr<const Dataset::Lens>> lenses;
  ColmapModel cams_only;  // cameras only: all pinhole_camera() reads besides the image itself
  cams_only.cameras = model.cameras;
  cams_only.cameras_file = model.cameras_file;
  cams_only.source_dir = model.source_dir;
  if (options.undistort) {
    for (auto& [id, cam] : cams_only.cameras) {
      LensParams src;
      if (!colmap_lens(cam, &src)) continue;
      auto lens = std::make_shared<Dataset::Lens>();
      lens->source = src;
      lens->pinhole = undistorted_pinhole(src);
      cam.model = "PINHOLE";
      cam.model_id = 1;
      cam.width = lens->pinhole.width;
      cam.height = lens->pinhole.height;
      cam.params = {lens->pinhole.fx, lens->pinhole.fy, lens->pinhole.cx, lens->pinhole.cy};
      lenses[id] = lens;
    }
  }
  // Cameras (a distorted model throws here, naming it) in model order, which is by name.
  for (size_t i = 0; i < model.images.size(); ++i) {
    SourceFrame& f = cap.frames[i];
    f.camera = pinhole_camera(cams_only, model.images[i]);
    const auto it = lenses.find(model.images[i].camera_id);
    if (it != lenses.end()) f.lens = it->second;
  }

  cap.points.xyz.reserve(model.points.size());
  cap.points.rgb.reserve(model.points.size());
  for (const ColmapPoint& p : model.points) {
    cap.points.xyz.push_back({static_cast<float>(p.xyz[0]), static_cast<float>(p.xyz[1]), static_cast<float>(p.xyz[2])});
    cap.points.rgb.push_back({p.rgb[0], p.rgb[1], p.rgb[2]});
  }
  return cap;
}

}  // namespace gss
