#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "support/test_data.h"
#include "gsscale/errors.h"
#include "gsscale/ply.h"
#include "gsscale/procedural.h"
#include "support/test_data.h"

namespace fs = std::filesystem;

namespace {

fs::path scratch_dir(const std::string& name) { return gss::test::scratch_dir("gss_test_ply_" + name); }

bool has_tmp_files(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().filename().string().find(".tmp") != std::string::npos) return true;
  }
  return false;
}

struct Prop {
  std::string type;  // PLY type name
  std::string name;
};

// The Inria property list for an SH degree, optionally with normals.
std::vector<Prop> inria_props(int degree, bool normals) {
  std::vector<Prop> p = {{"float", "x"}, {"float", "y"}, {"float", "z"}};
  if (normals) p.insert(p.end(), {{"float", "nx"}, {"float", "ny"}, {"float", "nz"}});
  for (int i = 0; i < 3; ++i) p.push_back({"float", "f_dc_" + std::to_string(i)});
  const int rest = 3 * ((degree + 1) * (degree + 1) - 1);
  for (int i = 0; i < rest; ++i) p.push_back({"float", "f_rest_" + std::to_string(i)});
  p.push_back({"float", "opacity"});
  for (int i = 0; i < 3; ++i) p.push_back({"float", "scale_" + std::to_string(i)});
  for (int i = 0; i < 4; ++i) p.push_back({"float", "rot_" + std::to_string(i)});
  return p;
}

template <typename T>
void append(std::string* out, T v, bool big) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big) std::reverse(b, b + sizeof(T));
  out->append(b, sizeof(T));
}

void append_typed(std::string* out, const std::string& type, double v, bool big) {
  if (type == "float") append<float>(out, static_cast<float>(v), big);
  else if (type == "double") append<double>(out, v, big);
  else if (type == "uchar") append<uint8_t>(out, static_cast<uint8_t>(v), big);
  else if (type == "char") append<int8_t>(out, static_cast<int8_t>(v), big);
  else if (type == "short") append<int16_t>(out, static_cast<int16_t>(v), big);
  else if (type == "ushort") append<uint16_t>(out, static_cast<uint16_t>(v), big);
  else if (type == "int") append<int32_t>(out, static_cast<int32_t>(v), big);
  else if (type == "uint") append<uint32_t>(out, static_cast<uint32_t>(v), big);
  else FAIL("test bug: type " << type);
}

// Writes a PLY by hand. rows[n][i] is the value of props[i]; count overrides the header count if >= 0.
void write_custom(const fs::path& path, const std::string& format, const std::vector<Prop>& props,
                  const std::vector<std::vector<double>>& rows, long long count = -1) {
  std::ostringstream h;
  h << "ply\nformat " << format << " 1.0\ncomment hand-made test file\n";
  h << "element vertex " << (count >= 0 ? static_cast<unsigned long long>(count) : rows.size()) << "\n";
  for (const Prop& p : props) h << "property " << p.type << " " << p.name << "\n";
  h << "end_header\n";
  std::string body;
  const bool big = format == "binary_big_endian";
  for (const auto& row : rows) {
    for (size_t i = 0; i < props.size(); ++i) {
      if (format == "ascii") {
        std::ostringstream v;
        v.precision(17);
        v << row[i];
        body += v.str() + (i + 1 < props.size() ? " " : "\n");
      } else {
        append_typed(&body, props[i].type, row[i], big);
      }
    }
  }
  std::ofstream out(path, std::ios::binary);
  out << h.str() << body;
}

// Rows for inria_props: value = n * 1000 + property index (+ 0.25), easy to check after a read.
std::vector<std::vector<double>> numbered_rows(size_t n, size_t nprops) {
  std::vector<std::vector<double>> rows(n, std::vector<double>(nprops));
  for (size_t r = 0; r < n; ++r) {
    for (size_t i = 0; i < nprops; ++i) rows[r][i] = static_cast<double>(r * 1000 + i) + 0.25;
  }
  return rows;
}

// Expects read_ply to throw an InputError whose message names the file and contains `needle`.
void require_input_error(const fs::path& path, const std::string& needle) {
  try {
    gss::read_ply(path.string());
    FAIL("read_ply accepted " << path);
  } catch (const gss::InputError& e) {
    const std::string msg = e.what();
    INFO("message: " << msg);
    CHECK(msg.find(path.filename().string()) != std::string::npos);
    CHECK(msg.find(needle) != std::string::npos);
  }
}

// The body of a binary PLY as floats, found after "end_header\n".
std::vector<float> raw_body_floats(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string marker = "end_header\n";
  const size_t at = bytes.find(marker);
  REQUIRE(at != std::string::npos);
  const size_t start = at + marker.size();
  std::vector<float> f((bytes.size() - start) / 4);
  std::memcpy(f.data(), bytes.data() + start, f.size() * 4);
  return f;
}

bool all_finite(const std::vector<float>& v) {
  for (float x : v) {
    if (!std::isfinite(x)) return false;
  }
  return true;
}

}  // namespace

TEST_CASE("ply: write then read is bit-exact for SH degrees 0..3", "[unit]") {
  const fs::path dir = scratch_dir("roundtrip");
  for (int degree = 0; degree <= 3; ++degree) {
    INFO("degree " << degree);
    const gss::GaussianSet g = gss::make_torus_scene(257, degree, 11u + degree);
    const fs::path path = dir / ("scene_sh" + std::to_string(degree) + ".ply");
    gss::write_ply(path.string(), g);
    CHECK_FALSE(has_tmp_files(dir));
    const gss::GaussianSet r = gss::read_ply(path.string());
    REQUIRE(r.size() == g.size());
    CHECK(r.sh_degree == degree);
    CHECK(std::memcmp(r.means.data(), g.means.data(), g.means.size() * 4) == 0);
    CHECK(std::memcmp(r.log_scales.data(), g.log_scales.data(), g.log_scales.size() * 4) == 0);
    CHECK(std::memcmp(r.quats.data(), g.quats.data(), g.quats.size() * 4) == 0);
    CHECK(std::memcmp(r.opacity_logits.data(), g.opacity_logits.data(), g.opacity_logits.size() * 4) == 0);
    REQUIRE(r.sh_coeffs.size() == g.sh_coeffs.size());
    CHECK(std::memcmp(r.sh_coeffs.data(), g.sh_coeffs.data(), g.sh_coeffs.size() * 4) == 0);
  }
  // Overwriting an existing file also goes through the temp file.
  const gss::GaussianSet g = gss::make_random_scene(10, 1, 3);
  gss::write_ply((dir / "scene_sh0.ply").string(), g);
  CHECK(gss::read_ply((dir / "scene_sh0.ply").string()).size() == 10);
  CHECK_FALSE(has_tmp_files(dir));
  fs::remove_all(dir);
}

TEST_CASE("ply: an empty set round-trips", "[unit]") {
  const fs::path dir = scratch_dir("empty");
  gss::GaussianSet g;
  g.sh_degree = 2;
  gss::write_ply((dir / "empty.ply").string(), g);
  const gss::GaussianSet r = gss::read_ply((dir / "empty.ply").string());
  CHECK(r.size() == 0);
  CHECK(r.sh_degree == 2);
  fs::remove_all(dir);
}

TEST_CASE("ply: f_rest is transposed from channel-major to coefficient-major", "[unit]") {
  const fs::path dir = scratch_dir("transpose");
  const fs::path path = dir / "sh1.ply";
  const std::vector<Prop> props = inria_props(1, false);
  write_custom(path, "binary_little_endian", props, numbered_rows(2, props.size()));
  const gss::GaussianSet g = gss::read_ply(path.string());
  REQUIRE(g.size() == 2);
  REQUIRE(g.sh_degree == 1);
  // Props: x y z (0..2), f_dc (3..5), f_rest_0..8 (6..14), opacity 15, scale 16..18, rot 19..22.
  const float* sh = &g.sh_coeffs[1 * 4 * 3];  // vertex 1, [4, 3]
  CHECK(sh[0 * 3 + 1] == 1004.25f);            // f_dc_1
  CHECK(sh[1 * 3 + 0] == 1006.25f);            // f_rest_0: R, coefficient 1
  CHECK(sh[3 * 3 + 0] == 1008.25f);            // f_rest_2: R, coefficient 3
  CHECK(sh[1 * 3 + 1] == 1009.25f);            // f_rest_3: G, coefficient 1
  CHECK(sh[2 * 3 + 2] == 1013.25f);            // f_rest_7: B, coefficient 2
  CHECK(g.opacity_logits[1] == 1015.25f);
  CHECK(g.log_scales[1 * 3 + 2] == 1018.25f);
  CHECK(g.quats[1 * 4 + 0] == 1019.25f);
  CHECK(g.means[1 * 3 + 2] == 1002.25f);
  fs::remove_all(dir);
}

TEST_CASE("ply: any property order and extra properties of every type in ascii and both binaries", "[unit]") {
  const fs::path dir = scratch_dir("layouts");
  std::vector<Prop> props = inria_props(1, true);
  std::reverse(props.begin(), props.end());
  props.insert(props.begin() + 3, {"uchar", "red"});
  props.insert(props.begin(), {"double", "confidence"});
  props.push_back({"short", "label"});
  props.push_back({"uint", "id"});
  props.push_back({"char", "flag"});
  props.push_back({"ushort", "u16"});
  props.push_back({"int", "i32"});
  // Needed values as doubles and floats, to exercise conversion from double.
  for (Prop& p : props) {
    if (p.name == "x") p.type = "double";
  }
  std::vector<std::vector<double>> rows = numbered_rows(3, props.size());
  for (size_t i = 0; i < props.size(); ++i) {
    if (props[i].type != "float" && props[i].type != "double") {
      for (auto& row : rows) row[i] = 7;  // fits every integer type
    }
  }
  auto index_of = [&](const std::string& name) {
    for (size_t i = 0; i < props.size(); ++i) {
      if (props[i].name == name) return i;
    }
    FAIL("no property " << name);
    return size_t(0);
  };
  for (const std::string format : {"binary_little_endian", "binary_big_endian", "ascii"}) {
    INFO(format);
    const fs::path path = dir / (format + ".ply");
    write_custom(path, format, props, rows);
    const gss::GaussianSet g = gss::read_ply(path.string());
    REQUIRE(g.size() == 3);
    REQUIRE(g.sh_degree == 1);
    CHECK(g.means[2 * 3 + 0] == static_cast<float>(rows[2][index_of("x")]));
    CHECK(g.means[2 * 3 + 1] == static_cast<float>(rows[2][index_of("y")]));
    CHECK(g.opacity_logits[1] == static_cast<float>(rows[1][index_of("opacity")]));
    CHECK(g.quats[0 * 4 + 3] == static_cast<float>(rows[0][index_of("rot_3")]));
    CHECK(g.log_scales[2 * 3 + 1] == static_cast<float>(rows[2][index_of("scale_1")]));
    CHECK(g.sh_coeffs[1 * 12 + 2 * 3 + 1] == static_cast<float>(rows[1][index_of("f_rest_4")]));
  }
  fs::remove_all(dir);
}

TEST_CASE("ply: the shared SH3 file with normals", "[unit]") {
  GSS_REQUIRE_SHARED(path, "ply/kacytran1122_try_iter7000_sh3_9080.ply");
  const gss::GaussianSet g = gss::read_ply(path);
  REQUIRE(g.size() == 9080);
  REQUIRE(g.sh_degree == 3);
  CHECK(all_finite(g.means));
  CHECK(all_finite(g.sh_coeffs));
  CHECK(all_finite(g.log_scales));
  CHECK(all_finite(g.quats));
  CHECK(all_finite(g.opacity_logits));
  // 62 floats a row: x y z nx ny nz f_dc_0..2 f_rest_0..44 opacity scale_0..2 rot_0..3.
  const std::vector<float> raw = raw_body_floats(path);
  REQUIRE(raw.size() == 9080u * 62u);
  for (size_t n : {size_t(0), size_t(1234), size_t(9079)}) {
    INFO("vertex " << n);
    const float* row = &raw[n * 62];
    const float* sh = &g.sh_coeffs[n * 16 * 3];
    CHECK(g.means[n * 3 + 1] == row[1]);
    CHECK(sh[0 * 3 + 2] == row[8]);             // f_dc_2
    CHECK(sh[3 * 3 + 0] == row[9 + 2]);         // R, coefficient 3
    CHECK(sh[5 * 3 + 1] == row[9 + 15 + 4]);    // G, coefficient 5
    CHECK(sh[15 * 3 + 2] == row[9 + 30 + 14]);  // B, coefficient 15
    CHECK(g.opacity_logits[n] == row[54]);
    CHECK(g.log_scales[n * 3 + 2] == row[57]);
    CHECK(g.quats[n * 4 + 0] == row[58]);
    CHECK(g.quats[n * 4 + 3] == row[61]);
  }
}

TEST_CASE("ply: the shared SH0 file without normals", "[unit]") {
  GSS_REQUIRE_SHARED(path, "ply/douglas0406_GSHairLoD_donut_sh0_45624.ply");
  const gss::GaussianSet g = gss::read_ply(path);
  REQUIRE(g.size() == 45624);
  REQUIRE(g.sh_degree == 0);
  REQUIRE(g.sh_coeffs.size() == 45624u * 3u);
  CHECK(all_finite(g.means));
  CHECK(all_finite(g.sh_coeffs));
  CHECK(all_finite(g.log_scales));
  CHECK(all_finite(g.quats));
  CHECK(all_finite(g.opacity_logits));
  // 14 floats a row: x y z f_dc_0..2 opacity scale_0..2 rot_0..3.
  const std::vector<float> raw = raw_body_floats(path);
  REQUIRE(raw.size() == 45624u * 14u);
  const size_t n = 31337;
  const float* row = &raw[n * 14];
  CHECK(g.means[n * 3 + 0] == row[0]);
  CHECK(g.sh_coeffs[n * 3 + 1] == row[4]);
  CHECK(g.opacity_logits[n] == row[6]);
  CHECK(g.log_scales[n * 3 + 0] == row[7]);
  CHECK(g.quats[n * 4 + 2] == row[12]);
}

TEST_CASE("ply: malformed files give InputErrors naming the file", "[unit]") {
  const fs::path dir = scratch_dir("malformed");
  const std::vector<Prop> props = inria_props(2, true);
  const auto rows = numbered_rows(5, props.size());

  SECTION("truncated body") {
    const fs::path path = dir / "truncated_file.ply";
    write_custom(path, "binary_little_endian", props, rows);
    fs::resize_file(path, fs::file_size(path) - 7);
    require_input_error(path, "truncated");
  }
  SECTION("truncated ascii body") {
    const fs::path path = dir / "truncated_ascii.ply";
    write_custom(path, "ascii", props, rows, 6);  // header promises one more row than there is
    require_input_error(path, "truncated");
  }
  SECTION("bad magic") {
    const fs::path path = dir / "not_a_ply.ply";
    std::ofstream(path, std::ios::binary) << "PNG\n\x01\x02\x03 garbage";
    require_input_error(path, "not a PLY");
  }
  SECTION("empty file") {
    const fs::path path = dir / "empty_file.ply";
    std::ofstream(path, std::ios::binary).close();
    require_input_error(path, "not a PLY");
  }
  SECTION("missing property") {
    const fs::path path = dir / "missing_rot.ply";
    std::vector<Prop> p = props;
    p.pop_back();  // rot_3
    write_custom(path, "binary_little_endian", p, numbered_rows(5, p.size()));
    require_input_error(path, "rot_3");
  }
  SECTION("huge vertex count is rejected before allocating") {
    const fs::path path = dir / "huge_count.ply";
    write_custom(path, "binary_little_endian", props, rows, 1LL << 40);
    require_input_error(path, "1099511627776");
  }
  SECTION("huge vertex count in ascii") {
    const fs::path path = dir / "huge_ascii.ply";
    write_custom(path, "ascii", props, rows, 1LL << 40);
    require_input_error(path, "1099511627776");
  }
  SECTION("count that overflows 64 bits") {
    const fs::path path = dir / "overflow_count.ply";
    std::ofstream(path, std::ios::binary)
        << "ply\nformat binary_little_endian 1.0\nelement vertex 99999999999999999999999\nend_header\n";
    require_input_error(path, "element");
  }
  SECTION("NaN value") {
    const fs::path path = dir / "nan_value.ply";
    auto bad = rows;
    bad[3][props.size() - 8] = std::numeric_limits<double>::quiet_NaN();  // opacity of vertex 3
    write_custom(path, "binary_little_endian", props, bad);
    require_input_error(path, "vertex 3 property 'opacity' is NaN");
  }
  SECTION("infinite value in ascii") {
    const fs::path path = dir / "inf_value.ply";
    auto bad = rows;
    bad[1][0] = std::numeric_limits<double>::infinity();
    write_custom(path, "ascii", props, bad);
    require_input_error(path, "vertex 1 property 'x'");
  }
  SECTION("wrong f_rest count") {
    const fs::path path = dir / "ten_rest.ply";
    std::vector<Prop> p = inria_props(1, false);
    p.insert(p.begin() + 15, {"float", "f_rest_9"});
    write_custom(path, "binary_little_endian", p, numbered_rows(5, p.size()));
    require_input_error(path, "10 f_rest");
  }
  SECTION("vertex count smaller than the body (binary and ascii)") {
    const fs::path path = dir / "short_count.ply";
    write_custom(path, "binary_little_endian", props, rows, 4);  // 5 rows follow
    require_input_error(path, "wrong element count");
    const fs::path ascii = dir / "short_count_ascii.ply";
    write_custom(ascii, "ascii", props, rows, 3);
    require_input_error(ascii, "wrong element count");
  }
  SECTION("reordered properties with one missing") {
    const fs::path path = dir / "reordered_missing.ply";
    std::vector<Prop> p = props;
    std::reverse(p.begin(), p.end());
    p.erase(p.begin() + 2);  // rot_1 (reversed order: rot_3, rot_2, rot_1, ...): the error names it
    write_custom(path, "binary_little_endian", p, numbered_rows(5, p.size()));
    require_input_error(path, "rot_1");
  }
  SECTION("unsupported format") {
    const fs::path path = dir / "weird_format.ply";
    std::ofstream(path, std::ios::binary) << "ply\nformat binary_middle_endian 1.0\nend_header\n";
    require_input_error(path, "unsupported format");
  }
  SECTION("missing file") {
    require_input_error(dir / "no_such_file.ply", "no_such_file");
  }
  fs::remove_all(dir);
}
