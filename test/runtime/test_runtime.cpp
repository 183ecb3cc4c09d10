// The OpenCL runtime layer: checked calls, device choice, the ledger, buffers and the program cache.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "gsscale/devices.h"
#include "gsscale/ledger.h"
#include "runtime/buffer.h"
#include "runtime/context.h"
#include "support/device.h"
#include "support/scoped_env.h"
#include "support/test_data.h"

using namespace gss;
namespace fs = std::filesystem;

namespace {

using test::ScopedEnv;

}  // namespace

TEST_CASE("OpenCL errors carry the call and the error's name", "[runtime]") {
  CHECK(cl_error_name(CL_OUT_OF_RESOURCES) == "CL_OUT_OF_RESOURCES");
  CHECK(cl_error_name(CL_INVALID_KERNEL_NAME) == "CL_INVALID_KERNEL_NAME");
  CHECK(cl_error_name(-9999) == "CL_UNKNOWN_ERROR(-9999)");
  try {
    GSS_CL_CHECK(clReleaseMemObject(nullptr));
    FAIL("no exception");
  } catch (const ClError& e) {
    CHECK(e.code() == CL_INVALID_MEM_OBJECT);
    CHECK_THAT(e.what(), Catch::Contains("clReleaseMemObject(nullptr)") && Catch::Contains("CL_INVALID_MEM_OBJECT"));
  }
}

TEST_CASE("device choice: default rule, index, substring and clear errors", "[runtime]") {
  const auto devices = list_device_info();
  REQUIRE(!devices.empty());
  const DeviceChoice d = choose_device();
  CHECK(!d.reason.empty());
  CHECK(choose_device("0").device.label == devices[0].label);
  CHECK(choose_device(devices[0].name.substr(0, 4)).reason.find("matches") != std::string::npos);
  CHECK_THROWS_WITH(choose_device("99"), Catch::Contains("no device with that index") && Catch::Contains("[0]"));
  CHECK_THROWS_WITH(choose_device("no-such-device-xyz"), Catch::Contains("matches no device"));
  {
    ScopedEnv env("GSS_DEVICE", "0");
    CHECK(choose_device().reason == "GSS_DEVICE=0");
  }
}

TEST_CASE("the ledger tracks current and peak bytes per residency and owner", "[runtime]") {
  Ledger ledger;
  ledger.allocate(Residency::device, "means", 1000);
  ledger.allocate(Residency::device, "image", 500);
  ledger.allocate(Residency::mapped_host, "appearance", 4000);
  ledger.release(Residency::device, "image", 500);
  CHECK(ledger.current(Residency::device) == 1000);
  CHECK(ledger.peak(Residency::device) == 1500);
  CHECK(ledger.current(Residency::mapped_host) == 4000);
  REQUIRE(ledger.holders(Residency::device).size() == 1);
  CHECK(ledger.peak_holders(Residency::device)[0].owner == "means");
  ledger.set_device_budget(1200);
  try {
    ledger.allocate(Residency::device, "sort", 300);
    FAIL("no exception");
  } catch (const OutOfDeviceMemory& e) {
    CHECK_THAT(e.what(), Catch::Contains("\"sort\" requests 300 B") && Catch::Contains("budget of 1.17 KiB") &&
                             Catch::Contains("means 1000 B"));
  }
  CHECK(ledger.current(Residency::device) == 1000);  // the refused request left no trace
  ledger.reset_peaks();
  CHECK(ledger.peak(Residency::device) == 1000);
}

TEST_CASE("byte counts parse with units and reject garbage", "[runtime]") {
  CHECK(parse_bytes("2G") == 2ull << 30);
  CHECK(parse_bytes("512M") == 512ull << 20);
  CHECK(parse_bytes("1.5KiB") == 1536);
  CHECK(parse_bytes("1000") == 1000);
  CHECK_THROWS_AS(parse_bytes("lots"), InputError);
  CHECK_THROWS_AS(parse_bytes("3X"), InputError);
}

TEST_CASE("buffers go through the ledger, respect the budget and map host memory", "[runtime]") {
  Context& ctx = test::context();
  const uint64_t before = ctx.ledger().current(Residency::device);
  {
    Buffer b(ctx, "test buffer", 4096);
    CHECK(ctx.ledger().current(Residency::device) == before + 4096);
    std::vector<float> v(1024, 2.5f);
    b.upload(v);
    CHECK(b.download<float>(1024) == v);
    Buffer moved = std::move(b);
    CHECK(ctx.ledger().current(Residency::device) == before + 4096);
  }
  CHECK(ctx.ledger().current(Residency::device) == before);

  Buffer host(ctx, "appearance", 256 * sizeof(float), Residency::mapped_host);
  CHECK(ctx.ledger().current(Residency::mapped_host) >= 1024);
  float* p = static_cast<float*>(host.map());
  for (int i = 0; i < 256; ++i) p[i] = float(i);
  host.unmap(p);
  CHECK(host.download<float>(256)[255] == 255.f);

  ctx.ledger().set_device_budget(before + 1000);
  CHECK_THROWS_AS(Buffer(ctx, "too big", 2000), OutOfDeviceMemory);
  ctx.ledger().set_device_budget(0);
  Buffer empty(ctx, "empty", 0);
  CHECK(empty.mem() == nullptr);
}

TEST_CASE("a buffer wrapping host memory is counted as device bytes, never pooled, and syncs back", "[runtime]") {
  Context& ctx = test::context();
  const uint64_t before = ctx.ledger().current(Residency::device);
  const uint64_t pooled = ctx.ledger().pooled(Residency::device);
  std::vector<uint32_t> host(64 << 10, 7u);  // 256 KiB: a size the pool would keep
  {
    Buffer b = Buffer::wrap_host(ctx, "wrapped", host.data(), host.size() * sizeof(uint32_t));
    CHECK(ctx.ledger().current(Residency::device) == before + host.size() * sizeof(uint32_t));
    CHECK(b.download<uint32_t>(host.size()) == host);  // the device reads what the host wrote before
    b.fill_u32(0xabcd1234u);                           // a device command writes it
    b.sync_host();
    CHECK(std::all_of(host.begin(), host.end(), [](uint32_t w) { return w == 0xabcd1234u; }));
    Buffer moved = std::move(b);
  }
  CHECK(ctx.ledger().current(Residency::device) == before);
  CHECK(ctx.ledger().pooled(Residency::device) == pooled);  // host memory goes back to its owner, not the pool
  CHECK(Buffer::wrap_host(ctx, "wrapped", nullptr, 0).mem() == nullptr);
  ctx.ledger().set_device_budget(before + 1000);
  CHECK_THROWS_AS(Buffer::wrap_host(ctx, "too big", host.data(), 2000), OutOfDeviceMemory);
  ctx.ledger().set_device_budget(0);
  CHECK(ctx.ledger().current(Residency::device) == before);
}

TEST_CASE("program binaries are cached on disk and a corrupt entry is rebuilt", "[runtime]") {
  const fs::path cache = gss::test::scratch_dir("gss_test_kernel_cache");
  ScopedEnv env("GSS_CACHE_DIR", cache.string());
  {
    Context ctx;
    ctx.impl().kernel("sh.cl", "sh_fwd");
    CHECK(ctx.impl().programs().source_builds() == 1);
    CHECK(ctx.impl().programs().binary_loads() == 0);
  }
  std::vector<fs::path> entries;
  for (const auto& e : fs::directory_iterator(cache)) entries.push_back(e.path());
  REQUIRE(entries.size() == 1);
  {
    Context ctx;  // a second start loads the binary
    ctx.impl().kernel("sh.cl", "sh_fwd");
    CHECK(ctx.impl().programs().source_builds() == 0);
    CHECK(ctx.impl().programs().binary_loads() == 1);
  }
  std::ofstream(entries[0], std::ios::binary | std::ios::trunc) << "not a program binary";
  {
    Context ctx;  // the corrupt entry is ignored and rebuilt
    CHECK(ctx.impl().kernel("sh.cl", "sh_fwd") != nullptr);
    CHECK(ctx.impl().programs().source_builds() == 1);
  }
  CHECK(fs::file_size(entries[0]) > 100);
  fs::remove_all(cache);
}

TEST_CASE("a kernel that does not compile reports the build log with file and line", "[runtime]") {
  const fs::path dir = gss::test::scratch_dir("gss_test_broken_kernels");
  std::ofstream(dir / "common.cl") << "// empty prelude\n";
  std::ofstream(dir / "broken.cl") << "__kernel void f(__global float* x) {\n  x[0] = 1.f;\n  y = 2;\n}\n";
  ScopedEnv kernels("GSS_KERNEL_DIR", dir.string());
  ScopedEnv nocache("GSS_NO_KERNEL_CACHE", "1");
  Context ctx;
  try {
    ctx.impl().kernel("broken.cl", "f");
    FAIL("no exception");
  } catch (const ClError& e) {
    CHECK(e.code() == CL_BUILD_PROGRAM_FAILURE);
    CHECK_THAT(e.what(), Catch::Contains("broken.cl:3") && Catch::Contains("build log"));
  }
  CHECK_THROWS_WITH(ctx.impl().kernel("missing.cl", "f"), Catch::Contains("cannot read missing.cl"));
  fs::remove_all(dir);
}

TEST_CASE("an included source is expanded once, and its errors name its own file and line", "[runtime]") {
  const fs::path dir = gss::test::scratch_dir("gss_test_included_kernels");
  std::ofstream(dir / "common.cl") << "// empty prelude\n";
  std::ofstream(dir / "math.cl") << "inline float twice(float v) { return 2.f * v; }\n";
  // Included twice (directly and through other.cl): a second definition of twice would not compile.
  std::ofstream(dir / "other.cl") << "#include \"math.cl\"\ninline float four(float v) { return twice(twice(v)); }\n";
  std::ofstream(dir / "uses.cl") << "#include \"math.cl\"\n#include \"other.cl\"\n"
                                    "__kernel void f(__global float* x) { x[0] = four(x[0]); }\n";
  std::ofstream(dir / "broken_math.cl") << "inline float twice(float v) {\n  return 2.f * w;\n}\n";
  std::ofstream(dir / "uses_broken.cl") << "// first line\n#include \"broken_math.cl\"\n"
                                           "__kernel void f(__global float* x) { x[0] = twice(x[0]); }\n";
  std::ofstream(dir / "bad_directive.cl") << "#include \"math.cl\n";
  ScopedEnv kernels("GSS_KERNEL_DIR", dir.string());
  ScopedEnv nocache("GSS_NO_KERNEL_CACHE", "1");
  Context ctx;
  CHECK(ctx.impl().kernel("uses.cl", "f") != nullptr);
  try {
    ctx.impl().kernel("uses_broken.cl", "f");
    FAIL("no exception");
  } catch (const ClError& e) {
    CHECK_THAT(e.what(), Catch::Contains("broken_math.cl:2"));
  }
  CHECK_THROWS_WITH(ctx.impl().kernel("bad_directive.cl", "f"), Catch::Contains("bad_directive.cl:1: malformed #include"));
  fs::remove_all(dir);
}
