// NeRF-style captures as dataset frames: Blender / NeRF-synthetic (transforms_train.json and
// transforms_test.json) and nerfstudio (transforms.json). The files are parsed by core/transforms.h;
// this side resolves the images, their sizes, the lens and the initial points.
//
// Reduced copies (downscale N) live beside the originals with the image's folder suffixed by _N:
// images/a.png -> images_N/a.png (the layout nerfstudio's ns-process-data writes, so its copies are
// used as they are), train/r_0.png -> train_N/r_0.png; an image in the capture folder itself -> images_N/.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "core/lens.h"
#include "core/ply_points.h"
#include "core/transforms.h"
#include "gsscale/errors.h"
#include "train/capture_source.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw InputError(path.string() + ": read error");
  return s.str();
}

std::string reduced_name(const std::string& name, int N) {
  const fs::path p(name);
  const std::string suffix = "_" + std::to_string(N);
  const fs::path folder = p.parent_path();
  const fs::path reduced = folder.empty() ? fs::path("images" + suffix)
                                          : folder.parent_path() / (folder.filename().string() + suffix);
  return (reduced / p.filename()).generic_string();
}

// Everything but the split and the camera's intrinsics, which differ between the formats.
SourceCapture capture_at(const std::string& dir, const DatasetOptions& options, CaptureFormat format,
                         const std::string& listed_by) {
  if (!options.images_dir.empty())
    throw InputError("dataset '" + dir + "': DatasetOptions::images_dir is for COLMAP captures; the frames of '" +
                     listed_by + "' name their own image files");
  SourceCapture cap;
  cap.format = format;
  cap.image_root = dir;
  cap.listed_by = "in " + listed_by;
  cap.reduced_root = dir;
  std::error_code ec;
  cap.cache_key = fs::weakly_canonical(dir, ec).string() + "#" + std::to_string(options.downscale);
  return cap;
}

SourceFrame frame_at(const std::string& dir, const TransformsFrame& t, const std::string& origin, int N) {
  SourceFrame f;
  f.name = t.file_path;
  f.path = (fs::path(dir) / t.file_path).string();
  f.reduced_name = reduced_name(t.file_path, N);
  f.camera.viewmat = viewmat_from_opengl(t.camera_to_world);
  f.camera_origin = origin;
  return f;
}

// Frames are unique within a file (the parser checks); across files and through the _N rule they
// could still meet.
void check_distinct(const std::string& dir, const SourceCapture& cap, int N) {
  std::map<std::string, const SourceFrame*> names, reduced;
  for (const SourceFrame& f : cap.frames) {
    const auto n = names.emplace(f.name, &f);
    if (!n.second)
      throw InputError("dataset '" + dir + "': '" + f.name + "' is a frame of " + n.first->second->camera_origin +
                       " and of " + f.camera_origin);
    const auto r = reduced.emplace(f.reduced_name, &f);
    if (N > 1 && !r.second)
      throw InputError("dataset '" + dir + "': frames '" + r.first->second->name + "' and '" + f.name +
                       "' would share the reduced copy '" + f.reduced_name + "'; move one of them into a sub-folder");
  }
}

LensParams lens_of(const NerfstudioCamera& c) {
  LensParams l;
  l.fx = c.fx;
  l.fy = c.fy;
  l.cx = c.cx;
  l.cy = c.cy;
  l.k1 = c.k1;
  l.k2 = c.k2;
  l.k3 = c.k3;
  l.k4 = c.k4;
  l.p1 = c.p1;
  l.p2 = c.p2;
  l.width = c.width;
  l.height = c.height;
  return l;
}

}  // namespace

SourceCapture read_blender_source(const std::string& dir, const DatasetOptions& options) {
  SourceCapture cap = capture_at(dir, options, CaptureFormat::blender, "transforms_train.json and transforms_test.json");
  cap.split_from_file = true;  // the files are the split: test_every does not apply
  const int N = options.downscale;
  std::vector<double> angle;  // per frame: its file's camera_angle_x
  for (const bool test : {false, true}) {
    const fs::path file = fs::path(dir) / (test ? "transforms_test.json" : "transforms_train.json");
    std::error_code ec;
    if (!fs::is_regular_file(file, ec))
      throw InputError(file.string() + ": missing (a Blender capture has transforms_train.json and transforms_test.json)");
    const BlenderTransforms t = parse_blender_transforms(read_text(file), file.string());
    for (size_t i = 0; i < t.frames.size(); ++i) {
      SourceFrame f = frame_at(dir, t.frames[i], file.string() + " frames[" + std::to_string(i) + "]", N);
      f.test = test;
      cap.frames.push_back(std::move(f));
      angle.push_back(t.camera_angle_x);
    }
  }
  check_distinct(dir, cap, N);
  check_images_present(dir, cap, 1);  // the files give no size: the originals are needed for it

  // One camera_angle_x per file means one size for all frames (the first train frame's).
  const auto [w0, h0] = image_file_size(cap.frames[0].path);
  for (size_t i = 0; i < cap.frames.size(); ++i) {
    SourceFrame& f = cap.frames[i];
    const auto [w, h] = i == 0 ? std::make_pair(w0, h0) : image_file_size(f.path);
    if (w != w0 || h != h0)
      throw InputError("image '" + f.path + "' (" + f.camera_origin + ") is " + std::to_string(w) + "x" +
                       std::to_string(h) + " but '" + cap.frames[0].path + "' is " + std::to_string(w0) + "x" +
                       std::to_string(h0) + ": a Blender capture's frames share one camera, so one size");
    // nerfstudio's and 3DGS's reading: square pixels, the principal point at the image centre.
    const double focal = 0.5 * w / std::tan(0.5 * angle[i]);
    f.camera.fx = f.camera.fy = static_cast<float>(focal);
    f.camera.cx = 0.5f * static_cast<float>(w);
    f.camera.cy = 0.5f * static_cast<float>(h);
    f.camera.width = w;
    f.camera.height = h;
  }
  return cap;  // no points: the trainer starts from random ones
}

SourceCapture read_nerfstudio_source(const std::string& dir, const DatasetOptions& options) {
  SourceCapture cap = capture_at(dir, options, CaptureFormat::nerfstudio, "transforms.json");
  const int N = options.downscale;
  const fs::path file = fs::path(dir) / "transforms.json";
  const NerfstudioTransforms t = parse_nerfstudio_transforms(read_text(file), file.string());
  cap.split_from_file = t.has_split;
  const std::set<std::string> train(t.train_files.begin(), t.train_files.end());
  const std::set<std::string> test(t.test_files.begin(), t.test_files.end());
  // Frames with equal intrinsics share one lens (its undistorted pinhole camera is found once).
  std::map<std::array<double, 12>, std::shared_ptr<const Dataset::Lens>> lenses;
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const NerfstudioFrame& nf = t.frames[i];
    const std::string where = file.string() + " frames[" + std::to_string(i) + "]";
    if (t.has_split && !train.count(nf.pose.file_path) && !test.count(nf.pose.file_path)) continue;  // in neither list
    const NerfstudioCamera& c = nf.camera;
    if (c.model == "OPENCV_FISHEYE" || c.model == "EQUIRECTANGULAR")
      throw InputError(file.string() + ": camera_model: " + c.model +
                       " is not supported (gsscale undistorts only the OpenCV radial-tangential model); "
                       "undistort the images to pinhole ones first");
    SourceFrame f = frame_at(dir, nf.pose, where + " (w, h)", N);
    f.test = test.count(nf.pose.file_path) > 0;
    const LensParams lens = lens_of(c);
    const LensParams* pinhole = &lens;  // the camera the view presents: the file's, or the undistorted one
    if (is_distorted(lens)) {
      if (!options.undistort) {
        std::ostringstream s;
        s << where << ": distortion k1 " << c.k1 << " k2 " << c.k2 << " k3 " << c.k3 << " k4 " << c.k4 << " p1 " << c.p1
          << " p2 " << c.p2 << " (camera_model " << c.model
          << "): gsscale trains pinhole images; undistort them on load with DatasetOptions::undistort";
        throw InputError(s.str());
      }
      const std::array<double, 12> key = {c.fx, c.fy, c.cx, c.cy, c.k1, c.k2, c.k3, c.k4, c.p1, c.p2,
                                          double(c.width), double(c.height)};
      std::shared_ptr<const Dataset::Lens>& shared = lenses[key];
      if (!shared) {
        auto made = std::make_shared<Dataset::Lens>();
        made->source = lens;
        made->pinhole = undistorted_pinhole(lens);
        shared = made;
      }
      f.lens = shared;
      pinhole = &shared->pinhole;
    }
    f.camera.fx = static_cast<float>(pinhole->fx);
    f.camera.fy = static_cast<float>(pinhole->fy);
    f.camera.cx = static_cast<float>(pinhole->cx);
    f.camera.cy = static_cast<float>(pinhole->cy);
    f.camera.width = pinhole->width;
    f.camera.height = pinhole->height;
    cap.frames.push_back(std::move(f));
  }
  if (cap.frames.empty()) throw InputError(file.string() + ": train_filenames and the test list name no frame");
  check_distinct(dir, cap, N);
  check_images_present(dir, cap, N);

  if (!t.ply_file_path.empty()) {
    const fs::path ply = fs::path(dir) / t.ply_file_path;
    std::error_code ec;
    if (!fs::is_regular_file(ply, ec))
      throw InputError(file.string() + ": ply_file_path: '" + ply.string() + "' does not exist");
    cap.points = read_ply_points(ply.string());
  }
  return cap;
}

}  // namespace gss
