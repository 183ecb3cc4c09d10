#include <catch2/catch.hpp>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <unistd.h>

#include "support/test_data.h"
#include "gsscale/errors.h"
#include "core/npy.h"

namespace fs = std::filesystem;

namespace {

fs::path scratch_dir(const std::string& name) { return gss::test::scratch_dir("gss_test_npy_" + name); }

// A hand-built npy file: version, header dict and body bytes exactly as given.
void write_raw(const fs::path& p, int major, const std::string& dict, const std::string& body) {
  std::string header = dict;
  const size_t prefix = major == 1 ? 10 : 12;
  while ((prefix + header.size() + 1) % 64 != 0) header.push_back(' ');
  header.push_back('\n');
  std::ofstream f(p, std::ios::binary);
  f.write("\x93NUMPY", 6);
  f.put(static_cast<char>(major));
  f.put(0);
  const size_t len = header.size();
  for (size_t i = 0; i < (major == 1 ? 2u : 4u); ++i) f.put(static_cast<char>((len >> (8 * i)) & 0xff));
  f << header << body;
}

std::string bytes_of(const void* p, size_t n) { return std::string(static_cast<const char*>(p), n); }

bool message_contains(const std::function<void()>& fn, const std::string& needle) {
  try {
    fn();
  } catch (const gss::InputError& e) {
    return std::string(e.what()).find(needle) != std::string::npos;
  }
  return false;
}

}  // namespace

TEST_CASE("npy round trip float32/float64/int32", "[npy]") {
  const fs::path dir = scratch_dir("roundtrip");
  const std::vector<float> f = {1.5f, -2.25f, 3.0e-8f, 4.0f, 5.0f, 6.0f};
  const std::vector<double> d = {1.0 / 3.0, -1e300, 2.0};
  const std::vector<int32_t> i = {-7, 0, 2147483647, 42};

  gss::write_npy((dir / "f.npy").string(), {2, 3}, f.data());
  gss::write_npy((dir / "d.npy").string(), {3}, d.data());
  gss::write_npy((dir / "i.npy").string(), {2, 1, 2}, i.data());
  CHECK_FALSE(fs::exists(dir / "f.npy.tmp"));  // the temp file was renamed away

  const gss::NpyArray a = gss::read_npy((dir / "f.npy").string());
  CHECK(a.dtype == "<f4");
  CHECK(a.shape == std::vector<size_t>{2, 3});
  CHECK(a.to_float() == f);
  const std::vector<double> ad = a.to_double();
  for (size_t k = 0; k < f.size(); ++k) CHECK(ad[k] == static_cast<double>(f[k]));

  const gss::NpyArray b = gss::read_npy((dir / "d.npy").string());
  CHECK(b.dtype == "<f8");
  CHECK(b.shape == std::vector<size_t>{3});
  CHECK(b.to_double() == d);
  CHECK_THROWS_AS(b.to_int64(), gss::InputError);  // floats do not silently become integers

  const gss::NpyArray c = gss::read_npy((dir / "i.npy").string());
  CHECK(c.dtype == "<i4");
  CHECK(c.shape == std::vector<size_t>{2, 1, 2});
  CHECK(c.count() == 4);
  const std::vector<int64_t> ci = c.to_int64();
  for (size_t k = 0; k < i.size(); ++k) CHECK(ci[k] == i[k]);

  // The header is 64-byte aligned like numpy's (data offset divisible by 64).
  CHECK((fs::file_size(dir / "f.npy") - f.size() * 4) % 64 == 0);

  // Overwrite is atomic and replaces the content.
  const std::vector<double> d2 = {9.0};
  gss::write_npy((dir / "d.npy").string(), {}, d2.data());
  const gss::NpyArray s = gss::read_npy((dir / "d.npy").string());
  CHECK(s.shape.empty());
  CHECK(s.count() == 1);
  CHECK(s.to_double() == d2);
  fs::remove_all(dir);
}

TEST_CASE("npy reads versions 2.0/3.0 and other dtypes", "[npy]") {
  const fs::path dir = scratch_dir("versions");
  const int64_t i8[3] = {-5, 1LL << 40, 7};
  write_raw(dir / "v2.npy", 2, "{'descr': '<i8', 'fortran_order': False, 'shape': (3,), }", bytes_of(i8, 24));
  const gss::NpyArray a = gss::read_npy((dir / "v2.npy").string());
  CHECK(a.to_int64() == std::vector<int64_t>{-5, 1LL << 40, 7});

  const uint8_t u1[4] = {0, 1, 255, 3};
  write_raw(dir / "v3.npy", 3, "{'descr': '|u1', 'fortran_order': False, 'shape': (2, 2), }", bytes_of(u1, 4));
  const gss::NpyArray b = gss::read_npy((dir / "v3.npy").string());
  CHECK(b.to_double() == std::vector<double>{0, 1, 255, 3});

  const uint8_t b1[3] = {1, 0, 1};
  write_raw(dir / "b1.npy", 1, "{'descr': '|b1', 'fortran_order': False, 'shape': (3,), }", bytes_of(b1, 3));
  CHECK(gss::read_npy((dir / "b1.npy").string()).to_int64() == std::vector<int64_t>{1, 0, 1});

  const uint32_t u4[2] = {4000000000u, 3};
  write_raw(dir / "u4.npy", 1, "{'descr': '<u4', 'fortran_order': False, 'shape': (2,), }", bytes_of(u4, 8));
  CHECK(gss::read_npy((dir / "u4.npy").string()).to_int64() == std::vector<int64_t>{4000000000LL, 3});

  // Zero-sized arrays are legal.
  write_raw(dir / "empty.npy", 1, "{'descr': '<f4', 'fortran_order': False, 'shape': (0, 3), }", "");
  const gss::NpyArray e = gss::read_npy((dir / "empty.npy").string());
  CHECK(e.count() == 0);
  CHECK(e.to_float().empty());
  fs::remove_all(dir);
}

TEST_CASE("npy rejects bad files with the file name in the message", "[npy]") {
  const fs::path dir = scratch_dir("bad");
  const float body[6] = {1, 2, 3, 4, 5, 6};

  SECTION("missing file") {
    const std::string p = (dir / "nope.npy").string();
    CHECK(message_contains([&] { gss::read_npy(p); }, "nope.npy"));
  }
  SECTION("bad magic") {
    const fs::path p = dir / "magic.npy";
    std::ofstream(p, std::ios::binary) << "NOTNUMPY and some more bytes to be long enough";
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "magic"));
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "magic.npy"));
  }
  SECTION("truncated body") {
    const fs::path p = dir / "trunc.npy";
    write_raw(p, 1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", bytes_of(body, 20));
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "truncated"));
  }
  SECTION("huge shape does not allocate") {
    const fs::path p = dir / "huge.npy";
    write_raw(p, 1, "{'descr': '<f8', 'fortran_order': False, 'shape': (4000000000, 4000000000), }",
              bytes_of(body, 24));
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "truncated"));
  }
  SECTION("truncated header") {
    const fs::path p = dir / "thead.npy";
    write_raw(p, 1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", "");
    std::string all;
    {
      std::ifstream f(p, std::ios::binary);
      all.assign(std::istreambuf_iterator<char>(f), {});
    }
    std::ofstream(p, std::ios::binary | std::ios::trunc) << all.substr(0, 30);
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "truncated header"));
  }
  SECTION("fortran order rejected") {
    const fs::path p = dir / "fortran.npy";
    write_raw(p, 1, "{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }", bytes_of(body, 24));
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "fortran"));
  }
  SECTION("big-endian rejected") {
    const fs::path p = dir / "be.npy";
    write_raw(p, 1, "{'descr': '>f4', 'fortran_order': False, 'shape': (2, 3), }", bytes_of(body, 24));
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "dtype"));
  }
  SECTION("unsupported dtype rejected") {
    const fs::path p = dir / "obj.npy";
    write_raw(p, 1, "{'descr': '|O', 'fortran_order': False, 'shape': (2,), }", bytes_of(body, 16));
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "dtype"));
  }
  SECTION("unknown version rejected") {
    const fs::path p = dir / "v9.npy";
    write_raw(p, 1, "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", bytes_of(body, 24));
    std::fstream f(p, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(6);
    f.put(9);
    f.close();
    CHECK(message_contains([&] { gss::read_npy(p.string()); }, "version"));
  }
  fs::remove_all(dir);
}
