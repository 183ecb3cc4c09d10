// COLMAP sparse-model reader. Binary files are read whole and walked with a bounds-checked cursor: each
// count in a header is compared with the bytes left (divided by the smallest record it could describe)
// before any vector is reserved, so a corrupt count fails with a message instead of a huge allocation.
// Text files are parsed token by token with every number checked for range and finiteness. Both paths
// share one validation pass (dangling references, duplicates, an empty model), so they accept and
// reject the same models.
#include "core/colmap.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include <fmt/format.h>

#include "core/bytes.h"
#include "gsscale/errors.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

struct ModelInfo {
  int id;
  const char* name;
  int num_params;
};

// COLMAP's camera models, with the ids its binary format uses and how many parameters each stores.
constexpr ModelInfo kModels[] = {
    {0, "SIMPLE_PINHOLE", 3}, {1, "PINHOLE", 4},         {2, "SIMPLE_RADIAL", 4},
    {3, "RADIAL", 5},         {4, "OPENCV", 8},          {5, "OPENCV_FISHEYE", 8},
    {6, "FULL_OPENCV", 12},   {7, "FOV", 5},             {8, "SIMPLE_RADIAL_FISHEYE", 4},
    {9, "RADIAL_FISHEYE", 5}, {10, "THIN_PRISM_FISHEYE", 12},
};
constexpr int kMinParams = 3;

const ModelInfo* model_by_id(int64_t id) {
  for (const auto& m : kModels) {
    if (m.id == id) return &m;
  }
  return nullptr;
}

const ModelInfo* model_by_name(const std::string& name) {
  for (const auto& m : kModels) {
    if (name == m.name) return &m;
  }
  return nullptr;
}

[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw InputError("COLMAP '" + path + "': " + problem);
}

std::string join(const std::string& dir, const char* file) { return (fs::path(dir) / file).string(); }

void check_finite(const std::string& path, double v, const std::string& what) {
  if (!std::isfinite(v)) {
    std::ostringstream ss;
    ss << what << " is not a finite number (" << v << ")";
    fail(path, ss.str());
  }
}

// The quaternion is normalised later; only a zero (or overflowing) one cannot be.
void check_quaternion(const std::string& path, const double q[4], const std::string& who) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(n > 1e-12) || !std::isfinite(n)) fail(path, who + " has a zero-length rotation quaternion");
}

void check_size(const std::string& path, uint64_t w, uint64_t h, const std::string& who) {
  if (w == 0 || h == 0 || w > static_cast<uint64_t>(INT_MAX) || h > static_cast<uint64_t>(INT_MAX)) {
    fail(path, fmt::format("{} has an impossible size {}x{}", who, w, h));
  }
}

// ---------------------------------------------------------------------------------------------------
// Binary

std::vector<unsigned char> read_whole_file(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) fail(path, "file not found");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open file");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) fail(path, "cannot determine file size");
  in.seekg(0, std::ios::beg);
  std::vector<unsigned char> bytes(static_cast<size_t>(size));
  if (size > 0 && !in.read(reinterpret_cast<char*>(bytes.data()), size)) fail(path, "read error");
  return bytes;
}

// A cursor over a whole file. COLMAP writes little-endian; big-endian hosts swap.
class ByteReader {
 public:
  ByteReader(const std::string& path, const std::vector<unsigned char>& bytes)
      : path_(path), bytes_(bytes), swap_(!host_is_little_endian()) {}

  size_t remaining() const { return bytes_.size() - pos_; }
  const std::string& path() const { return path_; }

  template <typename T>
  T read(const char* what) {
    if (remaining() < sizeof(T)) truncated(what, sizeof(T));
    unsigned char b[sizeof(T)];
    std::memcpy(b, bytes_.data() + pos_, sizeof(T));
    if (swap_) std::reverse(b, b + sizeof(T));
    pos_ += sizeof(T);
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }

  double read_finite(const std::string& what) {
    const double v = read<double>(what.c_str());
    check_finite(path_, v, what);
    return v;
  }

  // A null-terminated string; a missing terminator means the file ends mid-record.
  std::string read_cstring(const char* what) {
    const unsigned char* start = bytes_.data() + pos_;
    const void* nul = std::memchr(start, 0, remaining());
    if (nul == nullptr) truncated(what, remaining() + 1);
    const size_t len = static_cast<const unsigned char*>(nul) - start;
    std::string s(reinterpret_cast<const char*>(start), len);
    pos_ += len + 1;
    return s;
  }

  // `count` records of at least `min_record` bytes each must fit in what is left of the file.
  void check_count(uint64_t count, size_t min_record, const std::string& what) const {
    if (count > remaining() / min_record) {
      fail(path_, fmt::format("claims {} {} but only {} bytes remain (each needs at least {}): truncated or corrupt",
                              count, what, remaining(), min_record));
    }
  }

  void check_end(const char* what) const {
    if (remaining() != 0) {
      fail(path_, fmt::format("{} unexpected bytes after the last {} (corrupt count?)", remaining(), what));
    }
  }

 private:
  [[noreturn]] void truncated(const char* what, size_t need) const {
    fail(path_, fmt::format("truncated: {} at byte {} needs {} bytes, {} remain", what, pos_, need, remaining()));
  }

  const std::string& path_;
  const std::vector<unsigned char>& bytes_;
  bool swap_;
  size_t pos_ = 0;
};

void read_cameras_bin(const std::string& path, ColmapModel* model) {
  const std::vector<unsigned char> bytes = read_whole_file(path);
  ByteReader r(path, bytes);
  const uint64_t count = r.read<uint64_t>("camera count");
  constexpr size_t kMinRecord = 4 + 4 + 8 + 8 + kMinParams * 8;
  r.check_count(count, kMinRecord, "cameras");
  for (uint64_t i = 0; i < count; ++i) {
    ColmapCamera cam;
    cam.id = r.read<uint32_t>("camera id");
    const std::string who = fmt::format("camera {}", cam.id);
    const int32_t model_id = r.read<int32_t>("camera model id");
    const ModelInfo* info = model_by_id(model_id);
    if (info == nullptr) fail(path, fmt::format("{} has unknown camera model id {}", who, model_id));
    cam.model = info->name;
    cam.model_id = info->id;
    const uint64_t w = r.read<uint64_t>("camera width");
    const uint64_t h = r.read<uint64_t>("camera height");
    check_size(path, w, h, who);
    cam.width = static_cast<int>(w);
    cam.height = static_cast<int>(h);
    cam.params.reserve(info->num_params);
    for (int p = 0; p < info->num_params; ++p) {
      cam.params.push_back(r.read_finite(fmt::format("{} parameter {}", who, p)));
    }
    if (!model->cameras.emplace(cam.id, cam).second) fail(path, fmt::format("duplicate camera id {}", cam.id));
  }
  r.check_end("camera");
}

void read_images_bin(const std::string& path, ColmapModel* model) {
  const std::vector<unsigned char> bytes = read_whole_file(path);
  ByteReader r(path, bytes);
  const uint64_t count = r.read<uint64_t>("image count");
  // id, qvec, tvec, camera id, a name of at least one character plus its terminator, point count.
  constexpr size_t kMinRecord = 4 + 4 * 8 + 3 * 8 + 4 + 2 + 8;
  constexpr size_t kPointRecord = 8 + 8 + 8;
  r.check_count(count, kMinRecord, "images");
  model->images.reserve(static_cast<size_t>(count));
  for (uint64_t i = 0; i < count; ++i) {
    ColmapImage im;
    im.id = r.read<uint32_t>("image id");
    const std::string who = fmt::format("image {}", im.id);
    for (double& q : im.qvec) q = r.read_finite(who + " quaternion");
    check_quaternion(path, im.qvec, who);
    for (double& t : im.tvec) t = r.read_finite(who + " translation");
    im.camera_id = r.read<uint32_t>("image camera id");
    im.name = r.read_cstring("image name");
    if (im.name.empty()) fail(path, who + " has an empty name");
    const uint64_t num_points = r.read<uint64_t>("image point count");
    r.check_count(num_points, kPointRecord, "2D points in " + who);
    im.xys.reserve(static_cast<size_t>(num_points));
    im.point3d_ids.reserve(static_cast<size_t>(num_points));
    for (uint64_t p = 0; p < num_points; ++p) {
      const double x = r.read_finite(who + " 2D point x");
      const double y = r.read_finite(who + " 2D point y");
      const int64_t pid = r.read<int64_t>("2D point's 3D point id");
      if (pid < -1) fail(path, fmt::format("{} has an invalid 3D point id {}", who, pid));
      im.xys.push_back({x, y});
      im.point3d_ids.push_back(pid);
    }
    model->images.push_back(std::move(im));
  }
  r.check_end("image");
}

void read_points_bin(const std::string& path, ColmapModel* model) {
  const std::vector<unsigned char> bytes = read_whole_file(path);
  ByteReader r(path, bytes);
  const uint64_t count = r.read<uint64_t>("point count");
  constexpr size_t kMinRecord = 8 + 3 * 8 + 3 + 8 + 8;
  constexpr size_t kTrackRecord = 4 + 4;
  r.check_count(count, kMinRecord, "points");
  model->points.reserve(static_cast<size_t>(count));
  for (uint64_t i = 0; i < count; ++i) {
    ColmapPoint pt;
    pt.id = r.read<uint64_t>("point id");
    const std::string who = fmt::format("point {}", pt.id);
    for (double& c : pt.xyz) c = r.read_finite(who + " position");
    for (uint8_t& c : pt.rgb) c = r.read<uint8_t>("point colour");
    pt.error = r.read_finite(who + " error");
    const uint64_t track_length = r.read<uint64_t>("point track length");
    r.check_count(track_length, kTrackRecord, "track elements in " + who);
    pt.track.reserve(static_cast<size_t>(track_length));
    for (uint64_t t = 0; t < track_length; ++t) {
      const uint32_t image_id = r.read<uint32_t>("track image id");
      const uint32_t idx = r.read<uint32_t>("track 2D point index");
      pt.track.emplace_back(image_id, idx);
    }
    model->points.push_back(std::move(pt));
  }
  r.check_end("point");
}

// ---------------------------------------------------------------------------------------------------
// Text

struct Token {
  std::string text;
  size_t end;  // offset just past the token in its line, so a name can take the rest of the line
};

std::vector<Token> tokenize(const std::string& line) {
  std::vector<Token> out;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i >= line.size()) break;
    const size_t start = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    out.push_back({line.substr(start, i - start), i});
  }
  return out;
}

std::string trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

// Reads a text file line by line, remembering the line number so every error can point at it.
class TextReader {
 public:
  explicit TextReader(const std::string& path) : path_(path) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) fail(path, "file not found");
    in_.open(path);
    if (!in_) fail(path, "cannot open file");
  }

  // The next line that is neither blank nor a comment; false at the end of the file.
  bool next_data_line(std::string* line) {
    while (next_raw_line(line)) {
      const std::string t = trim(*line);
      if (!t.empty() && t[0] != '#') return true;
    }
    return false;
  }

  // The very next line, blank or not (an image's POINTS2D line may be empty).
  bool next_raw_line(std::string* line) {
    if (!std::getline(in_, *line)) return false;
    ++line_no_;
    if (!line->empty() && line->back() == '\r') line->pop_back();
    return true;
  }

  [[noreturn]] void error(const std::string& problem) const {
    fail(path_, fmt::format("line {}: {}", line_no_, problem));
  }

  double to_double(const std::string& s, const char* what) const {
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0' || errno == ERANGE) error(std::string(what) + " '" + s + "' is not a number");
    if (!std::isfinite(v)) error(std::string(what) + " '" + s + "' is not a finite number");
    return v;
  }

  int64_t to_int(const std::string& s, int64_t lo, int64_t hi, const char* what) const {
    errno = 0;
    char* end = nullptr;
    const long long v = std::strtoll(s.c_str(), &end, 10);
    if (end == s.c_str() || *end != '\0' || errno == ERANGE || v < lo || v > hi) {
      error(fmt::format("{} '{}' is not an integer in [{}, {}]", what, s, lo, hi));
    }
    return v;
  }

  uint64_t to_u64(const std::string& s, const char* what) const {
    errno = 0;
    char* end = nullptr;
    const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
    if (s.empty() || s[0] == '-' || end == s.c_str() || *end != '\0' || errno == ERANGE) {
      error(std::string(what) + " '" + s + "' is not an unsigned integer");
    }
    return v;
  }

  uint32_t to_u32(const std::string& s, const char* what) const {
    return static_cast<uint32_t>(to_int(s, 0, UINT32_MAX, what));
  }

  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::ifstream in_;
  size_t line_no_ = 0;
};

void read_cameras_txt(const std::string& path, ColmapModel* model) {
  TextReader r(path);
  std::string line;
  while (r.next_data_line(&line)) {
    const std::vector<Token> tok = tokenize(line);
    if (tok.size() < 4) r.error("expected 'CAMERA_ID MODEL WIDTH HEIGHT PARAMS...'");
    ColmapCamera cam;
    cam.id = r.to_u32(tok[0].text, "camera id");
    const ModelInfo* info = model_by_name(tok[1].text);
    if (info == nullptr) r.error("camera " + tok[0].text + " has unknown camera model '" + tok[1].text + "'");
    cam.model = info->name;
    cam.model_id = info->id;
    const int64_t w = r.to_int(tok[2].text, 1, INT_MAX, "camera width");
    const int64_t h = r.to_int(tok[3].text, 1, INT_MAX, "camera height");
    cam.width = static_cast<int>(w);
    cam.height = static_cast<int>(h);
    if (tok.size() - 4 != static_cast<size_t>(info->num_params)) {
      r.error(fmt::format("camera {} ({}) has {} parameters, the model takes {}", tok[0].text, info->name,
                          tok.size() - 4, info->num_params));
    }
    for (size_t p = 4; p < tok.size(); ++p) cam.params.push_back(r.to_double(tok[p].text, "camera parameter"));
    if (!model->cameras.emplace(cam.id, cam).second) r.error(fmt::format("duplicate camera id {}", cam.id));
  }
}

void read_images_txt(const std::string& path, ColmapModel* model) {
  TextReader r(path);
  std::string line;
  while (r.next_data_line(&line)) {
    const std::vector<Token> tok = tokenize(line);
    if (tok.size() < 10) r.error("expected 'IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME'");
    ColmapImage im;
    im.id = r.to_u32(tok[0].text, "image id");
    for (int k = 0; k < 4; ++k) im.qvec[k] = r.to_double(tok[1 + k].text, "quaternion component");
    for (int k = 0; k < 3; ++k) im.tvec[k] = r.to_double(tok[5 + k].text, "translation component");
    im.camera_id = r.to_u32(tok[8].text, "camera id");
    // The name is the rest of the line, so a file name with spaces survives.
    im.name = trim(line.substr(tok[8].end));
    const std::string who = fmt::format("image {}", im.id);
    const double* q = im.qvec;
    if (!(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) > 1e-12)) {
      r.error(who + " has a zero-length rotation quaternion");
    }
    if (!r.next_raw_line(&line)) r.error(who + " is missing its POINTS2D line (file ends)");
    const std::vector<Token> pts = tokenize(line);
    if (pts.size() % 3 != 0) r.error(who + ": POINTS2D must be (X, Y, POINT3D_ID) triples");
    im.xys.reserve(pts.size() / 3);
    im.point3d_ids.reserve(pts.size() / 3);
    for (size_t p = 0; p < pts.size(); p += 3) {
      const double x = r.to_double(pts[p].text, "2D point x");
      const double y = r.to_double(pts[p + 1].text, "2D point y");
      im.xys.push_back({x, y});
      im.point3d_ids.push_back(r.to_int(pts[p + 2].text, -1, INT64_MAX, "3D point id"));
    }
    model->images.push_back(std::move(im));
  }
}

void read_points_txt(const std::string& path, ColmapModel* model) {
  TextReader r(path);
  std::string line;
  while (r.next_data_line(&line)) {
    const std::vector<Token> tok = tokenize(line);
    if (tok.size() < 8 || (tok.size() - 8) % 2 != 0) {
      r.error("expected 'POINT3D_ID X Y Z R G B ERROR' followed by (IMAGE_ID, POINT2D_IDX) pairs");
    }
    ColmapPoint pt;
    pt.id = r.to_u64(tok[0].text, "point id");
    for (int k = 0; k < 3; ++k) pt.xyz[k] = r.to_double(tok[1 + k].text, "point coordinate");
    for (int k = 0; k < 3; ++k) pt.rgb[k] = static_cast<uint8_t>(r.to_int(tok[4 + k].text, 0, 255, "colour"));
    pt.error = r.to_double(tok[7].text, "point error");
    pt.track.reserve((tok.size() - 8) / 2);
    for (size_t t = 8; t < tok.size(); t += 2) {
      pt.track.emplace_back(r.to_u32(tok[t].text, "track image id"), r.to_u32(tok[t + 1].text, "track 2D point index"));
    }
    model->points.push_back(std::move(pt));
  }
}

// ---------------------------------------------------------------------------------------------------
// Shared validation: the cross-file checks both formats need, and the canonical ordering.

void finish_model(ColmapModel* model, const std::string& cameras_path, const std::string& images_path,
                  const std::string& points_path) {
  if (model->images.empty()) fail(images_path, "the model has no images");
  if (model->cameras.empty()) fail(cameras_path, "the model has no cameras");

  std::unordered_map<uint32_t, size_t> image_index;
  for (size_t i = 0; i < model->images.size(); ++i) {
    const ColmapImage& im = model->images[i];
    if (!image_index.emplace(im.id, i).second) fail(images_path, fmt::format("duplicate image id {}", im.id));
    if (model->cameras.count(im.camera_id) == 0) {
      fail(images_path, fmt::format("image {} '{}' references camera {}, which {} does not define", im.id, im.name,
                                    im.camera_id, cameras_path));
    }
  }

  for (const ColmapPoint& pt : model->points) {
    for (const auto& [image_id, idx] : pt.track) {
      const auto it = image_index.find(image_id);
      if (it == image_index.end()) {
        fail(points_path, fmt::format("point {} is observed by image {}, which {} does not define", pt.id, image_id,
                                      images_path));
      }
      // Downstream code indexes the image's keypoints with this, so an out-of-range index is an error.
      if (idx >= model->images[it->second].xys.size()) {
        fail(points_path, fmt::format("point {} refers to 2D point {} of image {}, which has only {}", pt.id, idx,
                                      image_id, model->images[it->second].xys.size()));
      }
    }
  }

  std::sort(model->images.begin(), model->images.end(),
            [](const ColmapImage& a, const ColmapImage& b) { return a.name < b.name; });
  for (size_t i = 1; i < model->images.size(); ++i) {
    if (model->images[i].name == model->images[i - 1].name) {
      fail(images_path, "two images are named '" + model->images[i].name + "'");
    }
  }

  std::sort(model->points.begin(), model->points.end(),
            [](const ColmapPoint& a, const ColmapPoint& b) { return a.id < b.id; });
  for (size_t i = 1; i < model->points.size(); ++i) {
    if (model->points[i].id == model->points[i - 1].id) {
      fail(points_path, fmt::format("duplicate point id {}", model->points[i].id));
    }
  }
}

bool has_all(const fs::path& dir, const char* ext) {
  std::error_code ec;
  for (const char* stem : {"cameras", "images", "points3D"}) {
    if (!fs::is_regular_file(dir / (std::string(stem) + ext), ec)) return false;
  }
  return true;
}

bool has_any(const fs::path& dir, const char* ext) {
  std::error_code ec;
  for (const char* stem : {"cameras", "images", "points3D"}) {
    if (fs::exists(dir / (std::string(stem) + ext), ec)) return true;
  }
  return false;
}

// Where a model is looked for, in order.
std::vector<fs::path> model_candidates(const std::string& dir) {
  const fs::path root(dir);
  return {root, root / "sparse" / "0", root / "sparse"};
}

}  // namespace

ColmapModel read_colmap_binary(const std::string& dir) {
  ColmapModel model;
  model.source_dir = dir;
  const std::string cameras = join(dir, "cameras.bin");
  const std::string images = join(dir, "images.bin");
  const std::string points = join(dir, "points3D.bin");
  model.cameras_file = cameras;
  read_cameras_bin(cameras, &model);
  read_images_bin(images, &model);
  read_points_bin(points, &model);
  finish_model(&model, cameras, images, points);
  return model;
}

ColmapModel read_colmap_text(const std::string& dir) {
  ColmapModel model;
  model.source_dir = dir;
  const std::string cameras = join(dir, "cameras.txt");
  const std::string images = join(dir, "images.txt");
  const std::string points = join(dir, "points3D.txt");
  model.cameras_file = cameras;
  read_cameras_txt(cameras, &model);
  read_images_txt(images, &model);
  read_points_txt(points, &model);
  finish_model(&model, cameras, images, points);
  return model;
}

bool has_colmap_model(const std::string& dir) {
  for (const fs::path& c : model_candidates(dir))
    if (has_any(c, ".bin") || has_any(c, ".txt")) return true;
  return false;
}

ColmapModel read_colmap_model(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) fail(dir, "not a directory (expected a COLMAP model folder or capture root)");
  // A complete set wins; otherwise a partial one is read so the error names the missing file.
  for (const fs::path& c : model_candidates(dir)) {
    if (has_all(c, ".bin")) return read_colmap_binary(c.string());
    if (has_all(c, ".txt")) return read_colmap_text(c.string());
    if (has_any(c, ".bin")) return read_colmap_binary(c.string());
    if (has_any(c, ".txt")) return read_colmap_text(c.string());
  }
  fail(dir, "no COLMAP model found (looked for cameras/images/points3D .bin or .txt here, in sparse/0 and in sparse)");
}

bool colmap_lens(const ColmapCamera& c, LensParams* out) {
  const std::vector<double>& p = c.params;
  LensParams l;
  if (c.model == "SIMPLE_RADIAL" && p.size() == 4) {
    l.fx = l.fy = p[0];
    l.cx = p[1];
    l.cy = p[2];
    l.k1 = p[3];
  } else if (c.model == "RADIAL" && p.size() == 5) {
    l.fx = l.fy = p[0];
    l.cx = p[1];
    l.cy = p[2];
    l.k1 = p[3];
    l.k2 = p[4];
  } else if (c.model == "OPENCV" && p.size() == 8) {
    l.fx = p[0];
    l.fy = p[1];
    l.cx = p[2];
    l.cy = p[3];
    l.k1 = p[4];
    l.k2 = p[5];
    l.p1 = p[6];
    l.p2 = p[7];
  } else {
    return false;
  }
  l.width = c.width;
  l.height = c.height;
  *out = l;
  return true;
}

Camera pinhole_camera(const ColmapModel& model, const ColmapImage& image) {
  const std::string& file = model.cameras_file.empty() ? model.source_dir : model.cameras_file;
  const auto it = model.cameras.find(image.camera_id);
  if (it == model.cameras.end()) {
    fail(file, fmt::format("image '{}' references camera {}, which the model does not define", image.name,
                           image.camera_id));
  }
  const ColmapCamera& cam = it->second;
  Camera out;
  const std::vector<double>& p = cam.params;
  if (cam.model == "SIMPLE_PINHOLE" && p.size() == 3) {
    out.fx = out.fy = static_cast<float>(p[0]);
    out.cx = static_cast<float>(p[1]);
    out.cy = static_cast<float>(p[2]);
  } else if (cam.model == "PINHOLE" && p.size() == 4) {
    out.fx = static_cast<float>(p[0]);
    out.fy = static_cast<float>(p[1]);
    out.cx = static_cast<float>(p[2]);
    out.cy = static_cast<float>(p[3]);
  } else {
    fail(file, fmt::format("camera {} uses the distorted model {}", cam.id, cam.model) +
                   "; gsscale needs undistorted PINHOLE or SIMPLE_PINHOLE cameras: run `colmap image_undistorter` "
                   "on the capture and train on its output (DatasetOptions::undistort handles SIMPLE_RADIAL, "
                   "RADIAL and OPENCV itself)");
  }
  if (!(out.fx > 0) || !(out.fy > 0) || !std::isfinite(out.fx) || !std::isfinite(out.fy)) {
    fail(file, fmt::format("camera {} has a non-positive or overflowing focal length", cam.id));
  }
  out.width = cam.width;
  out.height = cam.height;

  // Normalise so a slightly denormalised stored quaternion still gives a rotation.
  const double* q = image.qvec;
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(n > 1e-12) || !std::isfinite(n)) {
    fail(file, "image '" + image.name + "' has a zero-length rotation quaternion");
  }
  const double w = q[0] / n, x = q[1] / n, y = q[2] / n, z = q[3] / n;
  const double R[9] = {
      1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
      2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
      2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y),
  };
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.viewmat[r * 4 + c] = static_cast<float>(R[r * 3 + c]);
    out.viewmat[r * 4 + 3] = static_cast<float>(image.tvec[r]);
  }
  out.viewmat[12] = out.viewmat[13] = out.viewmat[14] = 0.0f;
  out.viewmat[15] = 1.0f;
  return out;
}

}  // namespace gss
