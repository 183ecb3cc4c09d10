#include "core/colmap_write.h"

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <vector>

#include <unistd.h>

#include "gsscale/errors.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

// Little-endian byte sink (COLMAP's binary files are little-endian, like every host we build on).
class Bytes {
 public:
  template <typename T>
  void put(T v) {
    const size_t at = data_.size();
    data_.resize(at + sizeof(T));
    std::memcpy(data_.data() + at, &v, sizeof(T));
  }
  void put_cstring(const std::string& s) {
    data_.insert(data_.end(), s.begin(), s.end());
    data_.push_back('\0');
  }
  const std::vector<char>& data() const { return data_; }

 private:
  std::vector<char> data_;
};

// Writes through "<dir>/.<name>.tmp" and renames, so a crash never leaves a truncated model file.
void write_file(const fs::path& path, const char* data, size_t size) {
  const fs::path tmp = path.parent_path() / ("." + path.filename().string() + ".tmp");
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("cannot write '" + tmp.string() + "': " + std::strerror(errno));
    out.write(data, static_cast<std::streamsize>(size));
    out.close();
    if (!out) {
      const int err = errno;  // the failed write's reason (ENOSPC, EFBIG, EIO, ...)
      std::error_code ec;
      fs::remove(tmp, ec);
      throw Error("write failed for '" + tmp.string() + "': " + std::strerror(err));
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw Error("cannot rename '" + tmp.string() + "' to '" + path.string() + "': " + ec.message());
  }
}

void write_string(const fs::path& path, const std::string& s) { write_file(path, s.data(), s.size()); }

void check_dir(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error("COLMAP output folder '" + dir + "' does not exist");
}

// Doubles in text form with enough digits to read back bit-exact.
std::string num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

}  // namespace

void write_colmap_binary(const ColmapModel& model, const std::string& dir) {
  check_dir(dir);
  Bytes cams;
  cams.put<uint64_t>(model.cameras.size());
  for (const auto& [id, cam] : model.cameras) {
    cams.put<uint32_t>(id);
    cams.put<int32_t>(cam.model_id);
    cams.put<uint64_t>(static_cast<uint64_t>(cam.width));
    cams.put<uint64_t>(static_cast<uint64_t>(cam.height));
    for (double p : cam.params) cams.put<double>(p);
  }
  write_file(fs::path(dir) / "cameras.bin", cams.data().data(), cams.data().size());

  Bytes ims;
  ims.put<uint64_t>(model.images.size());
  for (const ColmapImage& im : model.images) {
    if (im.xys.size() != im.point3d_ids.size()) {
      throw Error("write_colmap: image '" + im.name + "' has " + std::to_string(im.xys.size()) + " 2D points but " +
                  std::to_string(im.point3d_ids.size()) + " point ids");
    }
    ims.put<uint32_t>(im.id);
    for (double q : im.qvec) ims.put<double>(q);
    for (double t : im.tvec) ims.put<double>(t);
    ims.put<uint32_t>(im.camera_id);
    ims.put_cstring(im.name);
    ims.put<uint64_t>(im.xys.size());
    for (size_t p = 0; p < im.xys.size(); ++p) {
      ims.put<double>(im.xys[p][0]);
      ims.put<double>(im.xys[p][1]);
      ims.put<int64_t>(im.point3d_ids[p]);
    }
  }
  write_file(fs::path(dir) / "images.bin", ims.data().data(), ims.data().size());

  Bytes pts;
  pts.put<uint64_t>(model.points.size());
  for (const ColmapPoint& pt : model.points) {
    pts.put<uint64_t>(pt.id);
    for (double c : pt.xyz) pts.put<double>(c);
    for (uint8_t c : pt.rgb) pts.put<uint8_t>(c);
    pts.put<double>(pt.error);
    pts.put<uint64_t>(pt.track.size());
    for (const auto& [image_id, idx] : pt.track) {
      pts.put<uint32_t>(image_id);
      pts.put<uint32_t>(idx);
    }
  }
  write_file(fs::path(dir) / "points3D.bin", pts.data().data(), pts.data().size());
}

void write_colmap_text(const ColmapModel& model, const std::string& dir) {
  check_dir(dir);
  std::ostringstream c;
  c << "# Camera list with one line of data per camera:\n"
    << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
    << "# Number of cameras: " << model.cameras.size() << "\n";
  for (const auto& [id, cam] : model.cameras) {
    c << id << ' ' << cam.model << ' ' << cam.width << ' ' << cam.height;
    for (double p : cam.params) c << ' ' << num(p);
    c << '\n';
  }
  write_string(fs::path(dir) / "cameras.txt", c.str());

  size_t observations = 0;
  for (const ColmapImage& im : model.images) observations += im.xys.size();
  std::ostringstream i;
  i << "# Image list with two lines of data per image:\n"
    << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
    << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
    << "# Number of images: " << model.images.size() << ", mean observations per image: "
    << (model.images.empty() ? 0.0 : double(observations) / double(model.images.size())) << "\n";
  for (const ColmapImage& im : model.images) {
    i << im.id;
    for (double q : im.qvec) i << ' ' << num(q);
    for (double t : im.tvec) i << ' ' << num(t);
    i << ' ' << im.camera_id << ' ' << im.name << '\n';
    for (size_t p = 0; p < im.xys.size(); ++p) {
      if (p) i << ' ';
      i << num(im.xys[p][0]) << ' ' << num(im.xys[p][1]) << ' ' << im.point3d_ids[p];
    }
    i << '\n';
  }
  write_string(fs::path(dir) / "images.txt", i.str());

  std::ostringstream p;
  p << "# 3D point list with one line of data per point:\n"
    << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
    << "# Number of points: " << model.points.size() << "\n";
  for (const ColmapPoint& pt : model.points) {
    p << pt.id;
    for (double x : pt.xyz) p << ' ' << num(x);
    for (uint8_t x : pt.rgb) p << ' ' << int(x);
    p << ' ' << num(pt.error);
    for (const auto& [image_id, idx] : pt.track) p << ' ' << image_id << ' ' << idx;
    p << '\n';
  }
  write_string(fs::path(dir) / "points3D.txt", p.str());
}

void write_colmap_model(const ColmapModel& model, const std::string& dir, bool text) {
  const fs::path target = fs::absolute(fs::path(dir)).lexically_normal();
  std::error_code ec;
  if (fs::exists(target, ec) && !(fs::is_directory(target, ec) && fs::is_empty(target, ec))) {
    throw Error("COLMAP output '" + target.string() + "' exists and is not an empty folder");
  }
  fs::create_directories(target.parent_path(), ec);
  std::string pattern = target.string() + ".tmp-XXXXXX";
  if (::mkdtemp(pattern.data()) == nullptr) {
    throw Error("cannot create a folder beside '" + target.string() + "': " + std::strerror(errno));
  }
  const fs::path tmp = pattern;
  try {
    write_colmap_binary(model, tmp.string());
    if (text) write_colmap_text(model, tmp.string());
    fs::remove(target, ec);  // an empty folder, if any: rename cannot replace it on every system
    fs::rename(tmp, target);
  } catch (const fs::filesystem_error& e) {
    fs::remove_all(tmp, ec);
    throw Error("cannot move the COLMAP model into '" + target.string() + "': " + e.code().message());
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
}

}  // namespace gss
