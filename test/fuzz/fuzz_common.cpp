#include "fuzz_common.h"

#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace gss::fuzz {
namespace {

struct Scratch {
  std::string dir;
  Scratch() {
    namespace fs = std::filesystem;
    std::error_code ec;
    std::string base = fs::is_directory("/dev/shm", ec) ? "/dev/shm" : fs::temp_directory_path().string();
    std::string tmpl = base + "/gss_fuzz_XXXXXX";
    if (mkdtemp(tmpl.data()) == nullptr) finding("cannot create the scratch folder");
    dir = tmpl;
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

}  // namespace

const std::string& scratch_dir() {
  static Scratch s;
  return s.dir;
}

std::string write_scratch(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = scratch_dir() + "/" + name;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) finding("cannot write a scratch file");
  if (size > 0 && std::fwrite(data, 1, size, f) != size) finding("short write to a scratch file");
  std::fclose(f);
  return path;
}

void write_colmap_container(const uint8_t* data, size_t size, const char* ext) {
  uint32_t len[2] = {0, 0};
  size_t pos = 0;
  for (uint32_t& l : len) {
    for (int b = 0; b < 4 && pos < size; ++b) l |= static_cast<uint32_t>(data[pos++]) << (8 * b);
  }
  const size_t cam_len = std::min<size_t>(len[0], size - pos);
  const size_t img_len = std::min<size_t>(len[1], size - pos - cam_len);
  const uint8_t* p = data + pos;
  write_scratch(std::string("cameras") + ext, p, cam_len);
  write_scratch(std::string("images") + ext, p + cam_len, img_len);
  write_scratch(std::string("points3D") + ext, p + cam_len + img_len, size - pos - cam_len - img_len);
}

}  // namespace gss::fuzz
