#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "core/colmap.h"
#include "gsscale/errors.h"
#include "support/input_error.h"
#include "support/test_data.h"

namespace fs = std::filesystem;
using gss::ColmapModel;
using gss::test::require_input_error;

namespace {

// A fresh folder per test so parallel ctest runs do not collide.
fs::path scratch_dir(const std::string& name) {
  fs::path dir = fs::temp_directory_path() / ("gss_test_colmap_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Copies a model folder's three files into a fresh scratch folder (the shared data is read-only).
fs::path copy_model(const std::string& src, const std::string& name) {
  const fs::path dir = scratch_dir(name);
  for (const auto& e : fs::directory_iterator(src)) {
    fs::copy_file(e.path(), dir / e.path().filename());
    fs::permissions(dir / e.path().filename(), fs::perms::owner_read | fs::perms::owner_write);
  }
  return dir;
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

template <typename T>
void poke(const fs::path& p, size_t offset, T v) {
  std::string b = read_bytes(p);
  REQUIRE(offset + sizeof(T) <= b.size());
  std::memcpy(&b[offset], &v, sizeof(T));
  write_bytes(p, b);
}

template <typename T>
T peek(const fs::path& p, size_t offset) {
  const std::string b = read_bytes(p);
  REQUIRE(offset + sizeof(T) <= b.size());
  T v;
  std::memcpy(&v, &b[offset], sizeof(T));
  return v;
}

// Runs `f`, which must throw gss::InputError whose message contains every string in `needles`.
// Replaces the whitespace-separated token `index` of the `line`-th data line (comments skipped).
void edit_text_token(const fs::path& p, int line, int index, const std::string& value) {
  std::istringstream in(read_bytes(p));
  std::ostringstream out;
  std::string l;
  int data_line = 0;
  while (std::getline(in, l)) {
    if (!l.empty() && l[0] != '#') {
      if (data_line == line) {
        std::istringstream ls(l);
        std::vector<std::string> tok;
        std::string t;
        while (ls >> t) tok.push_back(t);
        REQUIRE(static_cast<size_t>(index) < tok.size());
        tok[index] = value;
        l.clear();
        for (size_t i = 0; i < tok.size(); ++i) l += (i ? " " : "") + tok[i];
      }
      ++data_line;
    }
    out << l << "\n";
  }
  write_bytes(p, out.str());
}

bool close(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::max(std::abs(a), std::abs(b))); }

// The binary model and COLMAP's own text conversion of it must read identically.
void check_models_agree(const ColmapModel& bin, const ColmapModel& txt) {
  REQUIRE(bin.cameras.size() == txt.cameras.size());
  for (const auto& [id, cb] : bin.cameras) {
    REQUIRE(txt.cameras.count(id) == 1);
    const auto& ct = txt.cameras.at(id);
    CHECK(cb.model == ct.model);
    CHECK(cb.model_id == ct.model_id);
    CHECK(cb.width == ct.width);
    CHECK(cb.height == ct.height);
    REQUIRE(cb.params.size() == ct.params.size());
    for (size_t i = 0; i < cb.params.size(); ++i) CHECK(close(cb.params[i], ct.params[i]));
  }
  REQUIRE(bin.images.size() == txt.images.size());
  size_t bad = 0;
  for (size_t i = 0; i < bin.images.size(); ++i) {
    const auto& a = bin.images[i];
    const auto& b = txt.images[i];
    CHECK(a.name == b.name);
    CHECK(a.id == b.id);
    CHECK(a.camera_id == b.camera_id);
    for (int k = 0; k < 4; ++k) CHECK(close(a.qvec[k], b.qvec[k]));
    for (int k = 0; k < 3; ++k) CHECK(close(a.tvec[k], b.tvec[k]));
    REQUIRE(a.xys.size() == b.xys.size());
    CHECK(a.point3d_ids == b.point3d_ids);
    for (size_t p = 0; p < a.xys.size(); ++p) {
      if (!close(a.xys[p][0], b.xys[p][0]) || !close(a.xys[p][1], b.xys[p][1])) ++bad;
    }
  }
  CHECK(bad == 0);
  REQUIRE(bin.points.size() == txt.points.size());
  bad = 0;
  for (size_t i = 0; i < bin.points.size(); ++i) {
    const auto& a = bin.points[i];
    const auto& b = txt.points[i];
    bool ok = a.id == b.id && close(a.error, b.error) && a.track == b.track;
    for (int k = 0; k < 3; ++k) ok = ok && close(a.xyz[k], b.xyz[k]) && a.rgb[k] == b.rgb[k];
    if (!ok) ++bad;
  }
  CHECK(bad == 0);
}

// Projects every triangulated point of every image with pinhole_camera and returns the worst
// reprojection error in pixels; this pins down the viewmat and intrinsics conventions.
double worst_reprojection(const ColmapModel& m) {
  std::map<uint64_t, const gss::ColmapPoint*> by_id;
  for (const auto& p : m.points) by_id[p.id] = &p;
  double worst = 0;
  for (const auto& im : m.images) {
    const gss::Camera cam = gss::pinhole_camera(m, im);
    const auto& V = cam.viewmat;
    for (size_t k = 0; k < im.xys.size(); ++k) {
      if (im.point3d_ids[k] < 0) continue;
      const auto* p = by_id.at(static_cast<uint64_t>(im.point3d_ids[k]));
      double c[3];
      for (int r = 0; r < 3; ++r) c[r] = V[r * 4] * p->xyz[0] + V[r * 4 + 1] * p->xyz[1] + V[r * 4 + 2] * p->xyz[2] + V[r * 4 + 3];
      REQUIRE(c[2] > 0);  // in front of the camera (+Z forward)
      const double u = cam.fx * c[0] / c[2] + cam.cx, v = cam.fy * c[1] / c[2] + cam.cy;
      worst = std::max(worst, std::hypot(u - im.xys[k][0], v - im.xys[k][1]));
    }
  }
  return worst;
}

}  // namespace

TEST_CASE("colmap statuette: binary and COLMAP's text agree, counts match", "[unit]") {
  GSS_REQUIRE_SHARED(sparse, "colmap/statuette/sparse/0");
  GSS_REQUIRE_SHARED(txt_dir, "colmap/statuette/sparse_txt");
  const ColmapModel bin = gss::read_colmap_binary(sparse);
  const ColmapModel txt = gss::read_colmap_text(txt_dir);
  CHECK(bin.cameras.size() == 23);
  CHECK(bin.images.size() == 23);
  CHECK(bin.points.size() == 1443);
  for (const auto& [id, c] : bin.cameras) CHECK(c.model == "PINHOLE");
  CHECK(std::is_sorted(bin.images.begin(), bin.images.end(),
                       [](const auto& a, const auto& b) { return a.name < b.name; }));
  CHECK(bin.images.front().name == "DSC_5283.jpg");
  check_models_agree(bin, txt);
  // Undistorted PINHOLE model: points reproject onto their keypoints within a couple of pixels.
  CHECK(worst_reprojection(bin) < 4.0);
}

TEST_CASE("colmap book: distorted and undistorted models, binary and text agree", "[unit]") {
  GSS_REQUIRE_SHARED(sparse, "colmap/book/sparse/0");
  GSS_REQUIRE_SHARED(txt_dir, "colmap/book/sparse_txt");
  GSS_REQUIRE_SHARED(und, "colmap/book/undistorted/sparse");
  GSS_REQUIRE_SHARED(und_txt, "colmap/book/undistorted/sparse_txt");
  const ColmapModel bin = gss::read_colmap_binary(sparse);
  CHECK(bin.cameras.size() == 7);
  CHECK(bin.images.size() == 7);
  CHECK(bin.points.size() == 699);
  for (const auto& [id, c] : bin.cameras) CHECK(c.model == "SIMPLE_RADIAL");
  check_models_agree(bin, gss::read_colmap_text(txt_dir));

  const ColmapModel ub = gss::read_colmap_binary(und);
  CHECK(ub.cameras.size() == 7);
  CHECK(ub.points.size() == 699);
  for (const auto& [id, c] : ub.cameras) CHECK(c.model == "PINHOLE");
  check_models_agree(ub, gss::read_colmap_text(und_txt));
  CHECK(worst_reprojection(ub) < 4.0);

  // The distorted model cannot be used as a pinhole camera.
  require_input_error([&] { gss::pinhole_camera(bin, bin.images.front()); },
                      {"SIMPLE_RADIAL", "cameras.bin", "image_undistorter",
                       "camera " + std::to_string(bin.images.front().camera_id)});
}

TEST_CASE("colmap read_colmap_model finds the model and prefers binary", "[unit]") {
  GSS_REQUIRE_SHARED(root, "colmap/statuette");
  GSS_REQUIRE_SHARED(book_und, "colmap/book/undistorted");
  const ColmapModel a = gss::read_colmap_model(root);  // capture root -> sparse/0
  CHECK(fs::path(a.source_dir) == fs::path(root) / "sparse" / "0");
  CHECK(a.points.size() == 1443);
  const ColmapModel b = gss::read_colmap_model(book_und);  // capture root -> sparse
  CHECK(fs::path(b.source_dir) == fs::path(book_und) / "sparse");
  CHECK(fs::path(b.cameras_file).filename() == "cameras.bin");

  // A folder with both formats reads the binary; with text only, the text.
  const fs::path both = copy_model(root + "/sparse/0", "both");
  for (const auto& e : fs::directory_iterator(root + "/sparse_txt")) fs::copy_file(e.path(), both / e.path().filename());
  CHECK(fs::path(gss::read_colmap_model(both.string()).cameras_file).filename() == "cameras.bin");
  const fs::path text_only = copy_model(root + "/sparse_txt", "textonly");
  const ColmapModel t = gss::read_colmap_model(text_only.string());
  CHECK(fs::path(t.cameras_file).filename() == "cameras.txt");
  CHECK(t.images.size() == 23);

  const fs::path empty = scratch_dir("nomodel");
  require_input_error([&] { gss::read_colmap_model(empty.string()); }, {empty.string(), "no COLMAP model"});
  require_input_error([&] { gss::read_colmap_model((empty / "nope").string()); }, {"nope"});
  fs::remove_all(both);
  fs::remove_all(text_only);
  fs::remove_all(empty);
}

TEST_CASE("colmap pinhole_camera on a synthetic SIMPLE_PINHOLE model", "[unit]") {
  const fs::path dir = scratch_dir("synthetic");
  write_bytes(dir / "cameras.txt", "# comment\n5 SIMPLE_PINHOLE 640 480 500 320 240\n");
  // 90 degrees about +Z (w = cos 45, z = sin 45), scaled by 2 on purpose: the reader must normalise.
  const double h = 2 * std::sqrt(0.5);
  std::ostringstream images;
  images << "# two lines per image\n3 " << h << " 0 0 " << h << " 1 2 3 5 my image.png\n10 20 -1 30 40 7\n"
         << "4 1 0 0 0 0 0 0 5 b.png\n\n";
  write_bytes(dir / "images.txt", images.str());
  write_bytes(dir / "points3D.txt", "7 0.5 0.5 4 255 128 0 0.25 3 1\n");
  const ColmapModel m = gss::read_colmap_text(dir.string());
  REQUIRE(m.images.size() == 2);
  CHECK(m.images[1].name == "my image.png");  // names with spaces survive; sorted by name
  CHECK(m.images[0].xys.empty());             // an empty POINTS2D line is a valid image
  const gss::Camera c = gss::pinhole_camera(m, m.images[1]);
  CHECK(c.fx == 500.0f);
  CHECK(c.fy == 500.0f);
  CHECK(c.cx == 320.0f);
  CHECK(c.cy == 240.0f);
  CHECK(c.width == 640);
  CHECK(c.height == 480);
  const float expect[16] = {0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1};
  for (int i = 0; i < 16; ++i) CHECK(c.viewmat[i] == Approx(expect[i]).margin(1e-6));
  CHECK(m.points[0].rgb[1] == 128);
  fs::remove_all(dir);
}

TEST_CASE("colmap binary: corrupt files throw InputError naming the file", "[unit]") {
  GSS_REQUIRE_SHARED(sparse, "colmap/statuette/sparse/0");
  const fs::path dir = copy_model(sparse, "bin");
  const std::string d = dir.string();
  auto read = [&] { gss::read_colmap_binary(d); };
  const std::map<std::string, std::string> originals = {
      {"cameras.bin", read_bytes(dir / "cameras.bin")},
      {"images.bin", read_bytes(dir / "images.bin")},
      {"points3D.bin", read_bytes(dir / "points3D.bin")}};
  auto restore = [&] {
    for (const auto& [f, b] : originals) write_bytes(dir / f, b);
  };
  REQUIRE_NOTHROW(read());

  SECTION("truncated") {
    for (const auto& [f, b] : originals) {
      for (size_t len : {size_t(0), size_t(5), size_t(8), size_t(30), b.size() / 2, b.size() - 1}) {
        write_bytes(dir / f, b.substr(0, len));
        INFO(f << " truncated to " << len);
        require_input_error(read, {f});
        restore();
      }
    }
  }
  SECTION("absurd counts") {
    const uint64_t huge = uint64_t(1) << 40;
    for (const auto& [f, b] : originals) {
      poke<uint64_t>(dir / f, 0, huge);
      require_input_error(read, {f, std::to_string(huge)});
      restore();
    }
    // Nested counts: the first image's 2D point count and the first point's track length.
    const std::string& im = originals.at("images.bin");
    const size_t name_end = im.find('\0', 8 + 4 + 56 + 4);
    poke<uint64_t>(dir / "images.bin", name_end + 1, huge);
    require_input_error(read, {"images.bin", std::to_string(huge)});
    restore();
    poke<uint64_t>(dir / "points3D.bin", 8 + 8 + 24 + 3 + 8, huge);
    require_input_error(read, {"points3D.bin", std::to_string(huge)});
    restore();
    // One record too many: the count fits the bytes, but the file ends mid-record.
    poke<uint64_t>(dir / "cameras.bin", 0, 24);
    require_input_error(read, {"cameras.bin"});
    restore();
    poke<uint64_t>(dir / "cameras.bin", 0, 22);  // a count too small leaves bytes over
    require_input_error(read, {"cameras.bin", "unexpected bytes"});
  }
  SECTION("unknown camera model id") {
    poke<int32_t>(dir / "cameras.bin", 12, 99);
    require_input_error(read, {"cameras.bin", "99"});
  }
  SECTION("NaN and inf values") {
    poke<double>(dir / "cameras.bin", 32, std::numeric_limits<double>::quiet_NaN());
    require_input_error(read, {"cameras.bin", "finite"});
    restore();
    poke<double>(dir / "images.bin", 12, std::numeric_limits<double>::infinity());
    require_input_error(read, {"images.bin", "finite"});
    restore();
    poke<double>(dir / "points3D.bin", 16, -std::numeric_limits<double>::infinity());
    require_input_error(read, {"points3D.bin", "finite"});
  }
  SECTION("duplicate ids") {
    poke<uint32_t>(dir / "cameras.bin", 8 + 56, peek<uint32_t>(dir / "cameras.bin", 8));
    require_input_error(read, {"cameras.bin", "duplicate"});
    restore();
    // The second point takes the first point's id.
    const uint64_t track0 = peek<uint64_t>(dir / "points3D.bin", 8 + 8 + 24 + 3 + 8);
    poke<uint64_t>(dir / "points3D.bin", 8 + 51 + track0 * 8, peek<uint64_t>(dir / "points3D.bin", 8));
    require_input_error(read, {"points3D.bin", "duplicate point id"});
    restore();
    // Duplicate an image by appending a copy of the whole file's first record with the count bumped.
    const std::string& im = originals.at("images.bin");
    const size_t first_end = im.find('\0', 72) + 1;
    const uint64_t npts = peek<uint64_t>(dir / "images.bin", first_end);
    const std::string record = im.substr(8, first_end + 8 + npts * 24 - 8);
    std::string dup = im + record;
    const uint64_t count = peek<uint64_t>(dir / "images.bin", 0) + 1;
    std::memcpy(&dup[0], &count, 8);
    write_bytes(dir / "images.bin", dup);
    require_input_error(read, {"images.bin", "duplicate image id"});
  }
  SECTION("dangling references") {
    poke<uint32_t>(dir / "images.bin", 8 + 4 + 56, 9999);  // camera id of the first image
    require_input_error(read, {"images.bin", "camera 9999"});
    restore();
    poke<uint32_t>(dir / "points3D.bin", 8 + 8 + 24 + 3 + 8 + 8, 9999);  // first track element's image
    require_input_error(read, {"points3D.bin", "image 9999"});
    restore();
    poke<uint32_t>(dir / "points3D.bin", 8 + 8 + 24 + 3 + 8 + 8 + 4, 1u << 30);  // its 2D point index
    require_input_error(read, {"points3D.bin", "2D point"});
  }
  SECTION("empty model and missing files") {
    write_bytes(dir / "images.bin", std::string(8, '\0'));
    require_input_error(read, {"images.bin", "no images"});
    restore();
    fs::remove(dir / "points3D.bin");
    require_input_error(read, {"points3D.bin", "not found"});
    require_input_error([&] { gss::read_colmap_model(d); }, {"points3D.bin"});
  }
  SECTION("random damage never crashes") {
    std::mt19937 rng(1234);
    for (int trial = 0; trial < 300; ++trial) {
      restore();
      auto it = originals.begin();
      std::advance(it, trial % 3);
      std::string b = it->second;
      if (trial % 2 == 0) {
        b.resize(rng() % b.size());
      } else {
        for (int k = 0; k < 4; ++k) b[rng() % b.size()] = static_cast<char>(rng());
      }
      write_bytes(dir / it->first, b);
      try {
        read();
      } catch (const gss::InputError& e) {
        CHECK(std::string(e.what()).find(".bin") != std::string::npos);
      }
    }
  }
  fs::remove_all(dir);
}

TEST_CASE("colmap text: corrupt files throw InputError naming the file", "[unit]") {
  GSS_REQUIRE_SHARED(txt_dir, "colmap/statuette/sparse_txt");
  const fs::path dir = copy_model(txt_dir, "txt");
  const std::string d = dir.string();
  auto read = [&] { gss::read_colmap_text(d); };
  REQUIRE_NOTHROW(read());

  SECTION("NaN and inf") {
    SECTION("camera param") { edit_text_token(dir / "cameras.txt", 0, 4, "nan"); }
    SECTION("quaternion") { edit_text_token(dir / "images.txt", 0, 1, "inf"); }
    SECTION("2D point") { edit_text_token(dir / "images.txt", 1, 0, "NaN"); }
    SECTION("xyz") { edit_text_token(dir / "points3D.txt", 0, 2, "-inf"); }
    SECTION("error") { edit_text_token(dir / "points3D.txt", 0, 7, "nan"); }
    const std::string msg = [&] {
      try {
        read();
      } catch (const gss::InputError& e) {
        return std::string(e.what());
      }
      return std::string("no error");
    }();
    INFO(msg);
    CHECK(msg.find(".txt': line ") != std::string::npos);
    CHECK(msg.find("finite") != std::string::npos);
  }
  SECTION("unknown model name and wrong parameter count") {
    edit_text_token(dir / "cameras.txt", 0, 1, "FANCY_LENS");
    require_input_error(read, {"cameras.txt", "FANCY_LENS"});
    fs::copy_file(txt_dir + "/cameras.txt", dir / "cameras.txt", fs::copy_options::overwrite_existing);
    write_bytes(dir / "cameras.txt", read_bytes(dir / "cameras.txt") + "99 PINHOLE 10 10 1 2 3\n");
    require_input_error(read, {"cameras.txt", "parameters"});
  }
  SECTION("duplicate ids") {
    SECTION("camera") {
      write_bytes(dir / "cameras.txt", read_bytes(dir / "cameras.txt") + "23 PINHOLE 10 10 1 1 5 5\n");
      require_input_error(read, {"cameras.txt", "duplicate camera id 23"});
    }
    SECTION("image") {
      edit_text_token(dir / "images.txt", 2, 0, "23");  // the second image takes the first's id
      require_input_error(read, {"images.txt", "duplicate image id 23"});
    }
    SECTION("point") {
      std::istringstream in(read_bytes(dir / "points3D.txt"));
      std::string l, first;
      while (std::getline(in, l) && first.empty()) {
        if (!l.empty() && l[0] != '#') first = l;
      }
      write_bytes(dir / "points3D.txt", read_bytes(dir / "points3D.txt") + first + "\n");
      require_input_error(read, {"points3D.txt", "duplicate point id"});
    }
  }
  SECTION("dangling references") {
    SECTION("camera") {
      edit_text_token(dir / "images.txt", 0, 8, "777");
      require_input_error(read, {"images.txt", "camera 777"});
    }
    SECTION("track image") {
      edit_text_token(dir / "points3D.txt", 0, 8, "555");
      require_input_error(read, {"points3D.txt", "image 555"});
    }
  }
  SECTION("malformed lines") {
    SECTION("bad integer") {
      edit_text_token(dir / "points3D.txt", 0, 4, "300");  // colour out of range
      require_input_error(read, {"points3D.txt", "line ", "300"});
    }
    SECTION("odd track") {
      write_bytes(dir / "points3D.txt", read_bytes(dir / "points3D.txt") + "9999 1 2 3 4 5 6 0.5 1\n");
      require_input_error(read, {"points3D.txt", "line "});
    }
    SECTION("missing POINTS2D line") {
      write_bytes(dir / "images.txt", read_bytes(dir / "images.txt") + "500 1 0 0 0 0 0 0 23 extra.jpg");
      require_input_error(read, {"images.txt", "POINTS2D"});
    }
    SECTION("garbage") {
      write_bytes(dir / "cameras.txt", std::string("\x01\x02\xff garbage\n"));
      require_input_error(read, {"cameras.txt"});
    }
  }
  SECTION("empty model and missing file") {
    write_bytes(dir / "images.txt", "# no images here\n");
    require_input_error(read, {"images.txt", "no images"});
    fs::remove(dir / "cameras.txt");
    require_input_error(read, {"cameras.txt", "not found"});
  }
  fs::remove_all(dir);
}
