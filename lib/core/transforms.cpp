// Blender and nerfstudio transforms files. Every field is looked up through one helper that knows its
// path in the file ("frames[3].fl_x"), so each refusal names the file and the field; numbers are range-
// checked in double before anything is converted, so no input reaches an undefined conversion.
#include "core/transforms.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <climits>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "core/image_files.h"
#include "gsscale/errors.h"

namespace gss {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// Poses and intrinsics beyond this are corrupt values, not scenes (and would overflow float later).
constexpr double kMaxMagnitude = 1e9;
constexpr double kPi = 3.14159265358979323846;

[[noreturn]] void fail(const std::string& file, const std::string& field, const std::string& problem) {
  throw InputError(file + ": " + (field.empty() ? "" : field + ": ") + problem);
}

json parse_json(const std::string& text, const std::string& file) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    // Python's json module writes NaN and Infinity, which JSON has no words for: say so plainly.
    const size_t at = e.byte > 0 ? e.byte - 1 : 0;  // e.byte: 1-based position of the last byte read
    auto starts_at = [&](size_t pos, const char* word) {
      return pos < text.size() && text.compare(pos, std::strlen(word), word) == 0;
    };
    for (const char* word : {"NaN", "Infinity", "-Infinity"}) {
      if (starts_at(at, word) || (at > 0 && starts_at(at - 1, word)))
        fail(file, "", std::string("a non-finite number (") + word + ") at byte " + std::to_string(e.byte) +
                           ": JSON has only finite numbers");
    }
    fail(file, "", std::string("not valid JSON: ") + e.what());
  } catch (const json::exception& e) {  // e.g. a number too large for a double
    fail(file, "", std::string("not valid JSON: ") + e.what());
  }
}

// A JSON object being read, with its path in the file for messages.
class Fields {
 public:
  Fields(const json& obj, std::string file, std::string path)
      : obj_(obj), file_(std::move(file)), path_(std::move(path)) {
    if (!obj_.is_object()) fail(file_, path_, "expected an object");
  }

  std::string where(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  bool has(const std::string& key) const { return obj_.contains(key); }
  const json& at(const std::string& key) const {
    if (!has(key)) fail(file_, where(key), "missing");
    return obj_.at(key);
  }
  const std::string& file() const { return file_; }

  double number(const std::string& key) const { return number_value(at(key), key); }
  double number_value(const json& v, const std::string& key) const {
    if (!v.is_number()) fail(file_, where(key), "expected a number, got " + std::string(v.type_name()));
    const double d = v.get<double>();
    if (!std::isfinite(d) || std::abs(d) > kMaxMagnitude) {
      std::ostringstream s;
      s << "the value " << d << " is out of range (|value| <= 1e9)";
      fail(file_, where(key), s.str());
    }
    return d;
  }
  // A positive whole number (800 and 800.0 alike: Python writers produce both).
  int size(const std::string& key) const {
    const double d = number(key);
    if (!(d >= 1 && d <= INT_MAX) || d != std::floor(d))
      fail(file_, where(key), "expected a positive whole number of pixels, got " + at(key).dump());
    return static_cast<int>(d);
  }
  std::string string(const std::string& key) const {
    const json& v = at(key);
    if (!v.is_string()) fail(file_, where(key), "expected a string, got " + std::string(v.type_name()));
    return v.get<std::string>();
  }

 private:
  const json& obj_;
  std::string file_, path_;
};

// A path inside the capture folder, normalised; refused when absolute, empty, or climbing out of it
// (reduced copies are cached under the same relative name, which must stay inside the cache).
std::string relative_path(const std::string& raw, const std::string& file, const std::string& field) {
  if (raw.empty()) fail(file, field, "empty path");
  if (raw.find('\0') != std::string::npos) fail(file, field, "the path contains a NUL character");
  const fs::path p(raw);
  if (p.is_absolute() || p.has_root_name() || p.has_root_directory())
    fail(file, field, "'" + raw + "' is absolute; paths are relative to the capture folder");
  const fs::path n = p.lexically_normal();
  const std::string s = n.generic_string();
  if (s.empty() || s == "." || *n.begin() == "..")
    fail(file, field, "'" + raw + "' is not a file inside the capture folder");
  if (!n.has_filename()) fail(file, field, "'" + raw + "' names a folder, not a file");
  return s;
}

std::array<double, 16> rigid_matrix(const json& v, const std::string& file, const std::string& field) {
  auto bad = [&](const std::string& why) { fail(file, field, why); };
  if (!v.is_array() || v.size() != 4) bad("expected 4x4 numbers");
  std::array<double, 16> m{};
  for (int r = 0; r < 4; ++r) {
    const json& row = v[size_t(r)];
    if (!row.is_array() || row.size() != 4) bad("expected 4x4 numbers");
    for (int c = 0; c < 4; ++c) {
      const json& x = row[size_t(c)];
      if (!x.is_number()) bad("expected 4x4 numbers (row " + std::to_string(r) + ", column " + std::to_string(c) +
                              " is " + x.type_name() + ")");
      const double d = x.get<double>();
      if (!std::isfinite(d) || std::abs(d) > kMaxMagnitude)
        bad("row " + std::to_string(r) + ", column " + std::to_string(c) + " is out of range (|value| <= 1e9)");
      m[size_t(r * 4 + c)] = d;
    }
  }
  if (std::abs(m[12]) > 1e-6 || std::abs(m[13]) > 1e-6 || std::abs(m[14]) > 1e-6 || std::abs(m[15] - 1) > 1e-6)
    bad("the last row is not 0 0 0 1");
  // Columns of the rotation: unit length, mutually orthogonal, right-handed.
  double worst = 0;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      double dot = 0;
      for (int r = 0; r < 3; ++r) dot += m[size_t(r * 4 + a)] * m[size_t(r * 4 + b)];
      worst = std::max(worst, std::abs(dot - (a == b ? 1.0 : 0.0)));
    }
  }
  const double det = m[0] * (m[5] * m[10] - m[6] * m[9]) - m[1] * (m[4] * m[10] - m[6] * m[8]) +
                     m[2] * (m[4] * m[9] - m[5] * m[8]);
  if (worst > 1e-3 || det < 0) bad("the upper-left 3x3 is not a rotation (scaled, sheared or mirrored)");
  return m;
}

// The frames array: a non-empty array of objects, each with file_path and transform_matrix.
const json& frames_of(const Fields& root) {
  const json& frames = root.at("frames");
  if (!frames.is_array()) fail(root.file(), "frames", "expected an array, got " + std::string(frames.type_name()));
  if (frames.empty()) fail(root.file(), "frames", "empty (the file has no views)");
  return frames;
}

TransformsFrame read_frame(const Fields& f) {
  TransformsFrame out;
  out.file_path = relative_path(f.string("file_path"), f.file(), f.where("file_path"));
  out.camera_to_world = rigid_matrix(f.at("transform_matrix"), f.file(), f.where("transform_matrix"));
  return out;
}

std::string frame_path(size_t i) { return "frames[" + std::to_string(i) + "]"; }

// Two frames naming one image would be one view trained twice under one name: refused.
template <typename Frame, typename PathOf>
void check_unique(const std::vector<Frame>& frames, const std::string& file, PathOf path_of) {
  std::map<std::string, size_t> seen;
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto [it, fresh] = seen.emplace(path_of(frames[i]), i);
    if (!fresh)
      fail(file, frame_path(i) + ".file_path", "'" + it->first + "' is also " + frame_path(it->second) + "'s image");
  }
}

// A split list: an array of paths, each a frame's, none repeated.
std::vector<std::string> file_list(const Fields& root, const std::string& key, const std::set<std::string>& frames) {
  const json& v = root.at(key);
  if (!v.is_array()) fail(root.file(), key, "expected an array of file paths, got " + std::string(v.type_name()));
  std::vector<std::string> out;
  std::set<std::string> seen;
  for (size_t i = 0; i < v.size(); ++i) {
    const std::string field = key + "[" + std::to_string(i) + "]";
    if (!v[i].is_string()) fail(root.file(), field, "expected a string, got " + std::string(v[i].type_name()));
    const std::string p = relative_path(v[i].get<std::string>(), root.file(), field);
    if (!frames.count(p)) fail(root.file(), field, "'" + p + "' is no frame's file_path");
    if (!seen.insert(p).second) fail(root.file(), field, "'" + p + "' is listed twice");
    out.push_back(p);
  }
  return out;
}

const char* const kCameraModels[] = {"PINHOLE", "SIMPLE_PINHOLE", "OPENCV", "OPENCV_FISHEYE", "EQUIRECTANGULAR"};
const char* const kDistortionKeys[] = {"k1", "k2", "k3", "k4", "p1", "p2"};

}  // namespace

BlenderTransforms parse_blender_transforms(const std::string& text, const std::string& file) {
  const json doc = parse_json(text, file);
  if (!doc.is_object()) fail(file, "", "expected a JSON object with camera_angle_x and frames");
  const Fields root(doc, file, "");
  BlenderTransforms out;
  out.camera_angle_x = root.number("camera_angle_x");
  if (!(out.camera_angle_x > 0 && out.camera_angle_x < kPi))
    fail(file, "camera_angle_x", "expected a field of view in (0, pi) radians, got " + root.at("camera_angle_x").dump());
  const json& frames = frames_of(root);
  for (size_t i = 0; i < frames.size(); ++i) {
    TransformsFrame f = read_frame(Fields(frames[i], file, frame_path(i)));
    // The NeRF-synthetic files name their PNGs without the extension ("./train/r_0").
    if (!has_image_extension(f.file_path)) f.file_path += ".png";
    out.frames.push_back(std::move(f));
  }
  check_unique(out.frames, file, [](const TransformsFrame& f) { return f.file_path; });
  return out;
}

NerfstudioTransforms parse_nerfstudio_transforms(const std::string& text, const std::string& file) {
  const json doc = parse_json(text, file);
  if (!doc.is_object()) fail(file, "", "expected a JSON object with frames");
  const Fields root(doc, file, "");

  // The model is the file's alone; without one, distortion keys anywhere mean OPENCV (nerfstudio's rule).
  std::string model;
  if (root.has("camera_model")) {
    model = root.string("camera_model");
    bool known = false;
    for (const char* m : kCameraModels) known = known || model == m;
    if (!known)
      fail(file, "camera_model", "unknown model '" + model +
                                     "' (nerfstudio's are PINHOLE, SIMPLE_PINHOLE, OPENCV, OPENCV_FISHEYE, EQUIRECTANGULAR)");
  }

  const json& frames = frames_of(root);
  NerfstudioTransforms out;
  bool any_distortion_key = false;
  for (size_t i = 0; i < frames.size(); ++i) {
    const Fields f(frames[i], file, frame_path(i));
    NerfstudioFrame nf;
    nf.pose = read_frame(f);
    NerfstudioCamera& cam = nf.camera;
    // A frame's own key wins over the file's; one that neither gives is an error naming the frame.
    auto intrinsic = [&](const std::string& key) -> const Fields& {
      if (f.has(key)) return f;
      if (root.has(key)) return root;
      fail(file, f.where(key), "missing (neither the frame nor the file gives it)");
    };
    cam.fx = intrinsic("fl_x").number("fl_x");
    cam.fy = intrinsic("fl_y").number("fl_y");
    cam.cx = intrinsic("cx").number("cx");
    cam.cy = intrinsic("cy").number("cy");
    cam.width = intrinsic("w").size("w");
    cam.height = intrinsic("h").size("h");
    if (!(cam.fx > 0)) fail(file, (f.has("fl_x") ? f : root).where("fl_x"), "the focal length must be positive");
    if (!(cam.fy > 0)) fail(file, (f.has("fl_y") ? f : root).where("fl_y"), "the focal length must be positive");
    double* coeffs[] = {&cam.k1, &cam.k2, &cam.k3, &cam.k4, &cam.p1, &cam.p2};
    for (int k = 0; k < 6; ++k) {
      const std::string key = kDistortionKeys[k];
      if (f.has(key) || root.has(key)) {
        any_distortion_key = true;
        *coeffs[k] = (f.has(key) ? f : root).number(key);
      }
    }
    // Newer nerfstudio writes the six as one array, in the order k1 k2 k3 k4 p1 p2.
    if (f.has("distortion_params")) {
      const json& d = f.at("distortion_params");
      if (!d.is_array() || d.size() != 6) fail(file, f.where("distortion_params"), "expected 6 numbers (k1 k2 k3 k4 p1 p2)");
      for (size_t k = 0; k < 6; ++k) *coeffs[k] = f.number_value(d[k], "distortion_params[" + std::to_string(k) + "]");
      any_distortion_key = true;
    }
    out.frames.push_back(std::move(nf));
  }
  if (model.empty()) model = any_distortion_key ? "OPENCV" : "PINHOLE";
  for (NerfstudioFrame& f : out.frames) f.camera.model = model;
  check_unique(out.frames, file, [](const NerfstudioFrame& f) { return f.pose.file_path; });

  std::set<std::string> names;
  for (const NerfstudioFrame& f : out.frames) names.insert(f.pose.file_path);
  const bool has_train = root.has("train_filenames");
  const char* test_key = root.has("test_filenames") ? "test_filenames" : root.has("val_filenames") ? "val_filenames" : nullptr;
  if (has_train != (test_key != nullptr)) {
    if (has_train) fail(file, "test_filenames", "missing (train_filenames is given; the split needs both lists)");
    fail(file, "train_filenames", std::string("missing (") + test_key + " is given; the split needs both lists)");
  }
  if (has_train) {
    out.has_split = true;
    out.train_files = file_list(root, "train_filenames", names);
    out.test_files = file_list(root, test_key, names);
    const std::set<std::string> train(out.train_files.begin(), out.train_files.end());
    for (size_t i = 0; i < out.test_files.size(); ++i) {
      if (train.count(out.test_files[i]))
        fail(file, std::string(test_key) + "[" + std::to_string(i) + "]",
             "'" + out.test_files[i] + "' is also in train_filenames");
    }
  }
  if (root.has("ply_file_path")) out.ply_file_path = relative_path(root.string("ply_file_path"), file, "ply_file_path");
  return out;
}

std::array<float, 16> viewmat_from_opengl(const std::array<double, 16>& m) {
  // Flipping the camera's Y and Z axes negates columns 1 and 2 of the camera-to-world rotation.
  double R[3][3], t[3];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R[r][c] = (c == 0 ? 1.0 : -1.0) * m[size_t(r * 4 + c)];
    t[r] = m[size_t(r * 4 + 3)];
  }
  std::array<float, 16> v{};
  for (int r = 0; r < 3; ++r) {
    double tr = 0;
    for (int k = 0; k < 3; ++k) {
      v[size_t(r * 4 + k)] = static_cast<float>(R[k][r]);
      tr -= R[k][r] * t[k];
    }
    v[size_t(r * 4 + 3)] = static_cast<float>(tr);
  }
  v[15] = 1.0f;
  return v;
}

}  // namespace gss
