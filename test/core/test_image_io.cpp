#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include <unistd.h>

#include "core/image_decode.h"
#include "support/test_data.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"

namespace fs = std::filesystem;

namespace {

fs::path scratch_dir(const std::string& name) { return gss::test::scratch_dir("gss_test_image_" + name); }

// Writes a grey w x h image to `path` (format by its extension) and returns the file's bytes.
std::string written_image_bytes(const fs::path& path, int w, int h) {
  gss::Image img;
  img.width = w;
  img.height = h;
  img.channels = 3;
  img.pixels.assign(size_t(w) * h * 3, 0.5f);
  gss::write_image(path.string(), img);
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

using Reader = void (*)(const std::string& path);

// The header check itself, then the two readers that must run it before OpenImageIO opens the file.
std::array<Reader, 3> header_checked_readers(Reader check) {
  return {check, +[](const std::string& p) { gss::read_image(p); },
          +[](const std::string& p) { gss::image_file_size(p); }};
}

}  // namespace

TEST_CASE("image_io: PNG round trip quantizes to 8 bits with clamping", "[unit]") {
  const fs::path dir = scratch_dir("png");
  gss::Image img;
  img.width = 5;
  img.height = 3;
  img.channels = 3;
  img.pixels.resize(5 * 3 * 3);
  for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = static_cast<float>(i) / 44.0f;
  img.pixels[0] = -0.5f;               // clamps to 0
  img.pixels[1] = 2.0f;                // clamps to 1
  img.pixels[2] = 0.5f / 255.0f + 1e-4f;  // rounds up to 1/255
  const fs::path path = dir / "out.png";
  gss::write_image(path.string(), img);
  for (const auto& e : fs::directory_iterator(dir)) CHECK(e.path().filename() == "out.png");

  const gss::Image back = gss::read_image(path.string());
  REQUIRE(back.width == 5);
  REQUIRE(back.height == 3);
  REQUIRE(back.channels == 3);
  REQUIRE(back.pixels.size() == img.pixels.size());
  CHECK(back.pixels[0] == 0.0f);
  CHECK(back.pixels[1] == 1.0f);
  CHECK(back.pixels[2] == Approx(1.0f / 255.0f));
  for (size_t i = 3; i < img.pixels.size(); ++i) {
    const float expected = std::round(std::min(img.pixels[i], 1.0f) * 255.0f) / 255.0f;
    CHECK(back.pixels[i] == Approx(expected).margin(1e-6));
  }
  // Single-channel and RGBA are fine too.
  img.channels = 1;
  img.pixels.assign(15, 0.25f);
  gss::write_image((dir / "grey.png").string(), img);
  CHECK(gss::read_image((dir / "grey.png").string()).channels == 1);
  fs::remove_all(dir);
}

TEST_CASE("image_io: errors name the file", "[unit]") {
  const fs::path dir = scratch_dir("errors");
  const fs::path missing = dir / "missing_image.png";
  try {
    gss::read_image(missing.string());
    FAIL("read a missing file");
  } catch (const gss::InputError& e) {
    CHECK(std::string(e.what()).find("missing_image.png") != std::string::npos);
  }
  const fs::path garbage = dir / "garbage_image.png";
  std::ofstream(garbage, std::ios::binary) << "definitely not a png";
  CHECK_THROWS_AS(gss::read_image(garbage.string()), gss::InputError);

  gss::Image img;
  img.width = 2;
  img.height = 2;
  img.channels = 3;
  img.pixels.assign(12, 0.5f);
  const fs::path bad = dir / "no_such_folder" / "x.png";
  try {
    gss::write_image(bad.string(), img);
    FAIL("wrote into a missing folder");
  } catch (const gss::Error& e) {
    CHECK(std::string(e.what()).find("x.png") != std::string::npos);
  }
  img.pixels.resize(5);  // does not match the dimensions
  CHECK_THROWS_AS(gss::write_image((dir / "y.png").string(), img), gss::Error);
  fs::remove_all(dir);
}

TEST_CASE("image_io: a PNG chunk longer than the file is refused before libpng allocates it", "[unit]") {
  const fs::path dir = scratch_dir("png_chunks");
  const fs::path good = dir / "good.png";
  const std::string bytes = written_image_bytes(good, 4, 4);
  REQUIRE(bytes.size() > 33);
  CHECK_NOTHROW(gss::check_png_chunks(good.string()));

  // The IHDR chunk (at byte 8) claims 1 GiB: the fuzzer's finding, a 1 GiB allocation from a tiny file.
  std::string huge = bytes;
  huge[8] = 0x40, huge[9] = 0, huge[10] = 0, huge[11] = 0;
  const fs::path huge_path = dir / "huge_chunk.png";
  std::ofstream(huge_path, std::ios::binary) << huge;
  for (const Reader read : header_checked_readers(gss::check_png_chunks)) {
    try {
      read(huge_path.string());
      FAIL("accepted a chunk of 1 GiB in a " << huge.size() << "-byte file");
    } catch (const gss::InputError& e) {
      const std::string what = e.what();
      CHECK(what.find("huge_chunk.png") != std::string::npos);
      CHECK(what.find("'IHDR' at byte 8 claims 1073741824 bytes") != std::string::npos);
    }
  }
  // Cut inside a chunk header, and cut inside the data: both truncated.
  for (const size_t keep : {size_t(30), bytes.size() - 5}) {
    const fs::path cut = dir / ("cut_" + std::to_string(keep) + ".png");
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, keep);
    CHECK_THROWS_AS(gss::check_png_chunks(cut.string()), gss::InputError);
  }
  // Not a PNG: left to the decoder.
  const fs::path other = dir / "other.png";
  std::ofstream(other, std::ios::binary) << "not a png at all";
  CHECK_NOTHROW(gss::check_png_chunks(other.string()));
  fs::remove_all(dir);
}

TEST_CASE("image_io: a JPEG whose IPTC block overruns its APP13 segment is refused before OpenImageIO reads it",
          "[unit]") {
  const fs::path dir = scratch_dir("jpeg_headers");
  const fs::path good = dir / "good.jpg";
  const std::string jpeg = written_image_bytes(good, 8, 8);
  REQUIRE(jpeg.size() > 4);
  CHECK_NOTHROW(gss::check_jpeg_headers(good.string()));

  // "Photoshop 3.0", 8BIM resource 0x0404 (IPTC), its size 185, then only 5 bytes: OpenImageIO 2.4 copies
  // the 180 bytes the dataset header claims from past the segment (found by fuzz_image).
  auto with_app13 = [&](const std::string& payload) {
    const size_t len = payload.size() + 2;
    return jpeg.substr(0, 2) + "\xff\xed" + char(len >> 8) + char(len & 0xff) + payload + jpeg.substr(2);
  };
  const std::string head = std::string("Photoshop 3.0\0", 14) + "8BIM" + std::string("\x04\x04\0\0\0\0", 6);
  const fs::path overrun = dir / "iptc_overrun.jpg";
  std::ofstream(overrun, std::ios::binary) << with_app13(head + std::string("\x00\xb9\x1c\x02\x41\x00\xb4", 7));
  for (const Reader read : header_checked_readers(gss::check_jpeg_headers))
    CHECK_THROWS_WITH(read(overrun.string()), Catch::Contains("iptc_overrun.jpg") &&
                                                  Catch::Contains("IPTC block claiming 185 bytes in a 31-byte APP13"));
  // The same block with its real size passes; a short segment that only begins like the signature does not.
  const fs::path fitting = dir / "iptc_fits.jpg";
  std::ofstream(fitting, std::ios::binary) << with_app13(head + std::string("\x00\x05\x1c\x02\x41\x00\x00", 7));
  CHECK_NOTHROW(gss::check_jpeg_headers(fitting.string()));
  const fs::path short_app13 = dir / "short_app13.jpg";
  std::ofstream(short_app13, std::ios::binary) << with_app13("Photoshop 3");
  CHECK_THROWS_AS(gss::check_jpeg_headers(short_app13.string()), gss::InputError);
  // The same overrun behind bytes that are no marker: libjpeg skips them to the next 0xFF and reads the
  // segment, so the check must find it too (found by fuzz_image: an EXIF segment whose length ends early).
  const fs::path hidden = dir / "iptc_behind_garbage.jpg";
  const std::string garbage = std::string("\x00\x13\x92\x02\xff\x00\x01", 7);  // FF 00: stuffed, not a marker
  std::ofstream(hidden, std::ios::binary)
      << jpeg.substr(0, 2) + garbage + with_app13(head + std::string("\x00\xb9\x1c\x02\x41\x00\xb4", 7)).substr(2);
  for (const Reader read : header_checked_readers(gss::check_jpeg_headers))
    CHECK_THROWS_WITH(read(hidden.string()), Catch::Contains("IPTC block claiming 185 bytes") &&
                                                 Catch::Contains("at byte 9"));
  // A segment length past the end of the file.
  const fs::path cut = dir / "cut_segment.jpg";
  std::ofstream(cut, std::ios::binary) << jpeg.substr(0, 2) + std::string("\xff\xe1\x7f\xff", 4) + "Exif";
  CHECK_THROWS_WITH(gss::check_jpeg_headers(cut.string()), Catch::Contains("runs past the end of the file"));
  fs::remove_all(dir);
}
