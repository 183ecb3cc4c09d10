// The checkpoint's file side (lib/train/checkpoint_files.h): a folder written here with write_npy and a
// hand-made state.json, then damaged one way per case. Every bad folder gives an InputError naming the
// file and the problem; no device is involved.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "gsscale/errors.h"
#include "core/npy.h"
#include "support/test_data.h"
#include "train/checkpoint_files.h"

namespace fs = std::filesystem;

namespace {

constexpr size_t kRows = 3;
constexpr int kDegree = 1;
const std::string kFingerprint = "3 views, 00000000deadbeef";

std::string state_text(const std::string& fields) {
  return "{\"format\": \"gsscale-checkpoint\", \"version\": " + std::to_string(gss::kCheckpointFormatVersion) +
         ", \"dataset\": \"" + kFingerprint + "\", " + fields + "}";
}
const std::string kGoodFields = "\"step\": 40, \"gaussians\": 3, \"sh_degree\": 1, \"scene_scale\": 2.5";

void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// A complete, valid checkpoint folder with kRows Gaussians at kDegree.
fs::path make_checkpoint(const std::string& name) {
  const fs::path dir = gss::test::scratch_dir("gss_test_ckpt_" + name);
  for (const gss::CheckpointTensor& t : gss::checkpoint_tensors(kDegree)) {
    const std::vector<size_t> shape = t.row == 1 ? std::vector<size_t>{kRows} : std::vector<size_t>{kRows, t.row};
    const std::string path = (dir / (t.name + ".npy")).string();
    if (t.integer) {
      std::vector<int32_t> v(kRows * t.row, 7);
      gss::write_npy(path, shape, v.data());
    } else {
      std::vector<float> v(kRows * t.row);
      for (size_t i = 0; i < v.size(); ++i) v[i] = 0.25f * float(i);
      gss::write_npy(path, shape, v.data());
    }
  }
  write_text(dir / "state.json", state_text(kGoodFields));
  return dir;
}

// The InputError message read_checkpoint_files throws for dir ("" when it does not throw one).
std::string error_of(const fs::path& dir, const std::string& fingerprint = kFingerprint) {
  try {
    gss::read_checkpoint_files(dir.string(), fingerprint);
  } catch (const gss::InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST_CASE("checkpoint files: a complete folder reads back with its fields and arrays", "[unit]") {
  const fs::path dir = make_checkpoint("good");
  const gss::CheckpointFiles c = gss::read_checkpoint_files(dir.string(), kFingerprint);
  CHECK(c.info.step == 40);
  CHECK(c.info.scene_scale == 2.5f);
  CHECK(c.sh_degree == kDegree);
  CHECK(c.gaussians == kRows);
  const std::vector<gss::CheckpointTensor> tensors = gss::checkpoint_tensors(kDegree);
  REQUIRE(c.arrays.size() == tensors.size());
  for (size_t i = 0; i < tensors.size(); ++i) CHECK(c.arrays[i].count() == kRows * tensors[i].row);
  CHECK(c.arrays[0].to_float()[5] == 1.25f);
  CHECK(c.info.splits.empty());

  write_text(dir / "state.json", state_text(kGoodFields + ", \"splits\": [{\"view\": 2, \"forced\": true, "
                                                          "\"regions\": [[0, 0, 32, 48], [32, 0, 50, 48]]}]"));
  const gss::CheckpointFiles split = gss::read_checkpoint_files(dir.string(), kFingerprint);
  REQUIRE(split.info.splits.size() == 1);
  CHECK(split.info.splits[0].view == 2);
  CHECK(split.info.splits[0].forced);
  CHECK(split.info.splits[0].regions == std::vector<std::array<int, 4>>{{0, 0, 32, 48}, {32, 0, 50, 48}});
}

TEST_CASE("checkpoint files: another version, another scene, or not a checkpoint is refused by name", "[unit]") {
  const fs::path dir = make_checkpoint("identity");
  const std::string state = (dir / "state.json").string();
  CHECK_THAT(error_of(dir, "12 views, 0123456789abcdef"),
             Catch::Contains("another dataset") && Catch::Contains(kFingerprint) && Catch::Contains("12 views"));

  const std::string newer = std::to_string(gss::kCheckpointFormatVersion + 1);
  write_text(dir / "state.json", "{\"format\": \"gsscale-checkpoint\", \"version\": " + newer + ", \"dataset\": \"" +
                                     kFingerprint + "\", " + kGoodFields + "}");
  CHECK_THAT(error_of(dir), Catch::Contains(state) && Catch::Contains("format version " + newer) &&
                                Catch::Contains("reads version " + std::to_string(gss::kCheckpointFormatVersion)));
  write_text(dir / "state.json", "{\"format\": \"gsscale-checkpoint\", \"dataset\": \"" + kFingerprint + "\", " +
                                     kGoodFields + "}");
  CHECK_THAT(error_of(dir), Catch::Contains("format version missing"));
  write_text(dir / "state.json", "{\"format\": \"something-else\", \"version\": 1}");
  CHECK_THAT(error_of(dir), Catch::Contains(state) && Catch::Contains("not a gsscale checkpoint"));
}

TEST_CASE("checkpoint files: malformed or out-of-range state fields are refused by name", "[unit]") {
  const fs::path dir = make_checkpoint("state");
  const std::string state = (dir / "state.json").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"", "malformed checkpoint state"},                       // empty file
      {"{\"format\": \"gsscale-checkpoint\", \"vers", "malformed checkpoint state"},  // truncated
      {"[1, 2, 3]", "not a JSON object"},
      {state_text("\"gaussians\": 3, \"sh_degree\": 1, \"scene_scale\": 2.5"), "'step' is missing"},
      {state_text("\"step\": -4, \"gaussians\": 3, \"sh_degree\": 1, \"scene_scale\": 2.5"), "'step' = -4"},
      {state_text("\"step\": 1e300, \"gaussians\": 3, \"sh_degree\": 1, \"scene_scale\": 2.5"), "'step' is not an integer"},
      {state_text("\"step\": 4, \"gaussians\": 1099511627776, \"sh_degree\": 1, \"scene_scale\": 2.5"),
       "'gaussians' = 1099511627776 is outside"},
      {state_text("\"step\": 4, \"gaussians\": 3, \"sh_degree\": 7, \"scene_scale\": 2.5"), "'sh_degree' = 7"},
      {state_text("\"step\": 4, \"gaussians\": 3, \"sh_degree\": 1, \"scene_scale\": -1"), "'scene_scale'"},
      {state_text("\"step\": 4, \"gaussians\": 3, \"sh_degree\": 1, \"scene_scale\": \"big\""), "'scene_scale'"},
      {state_text(kGoodFields + ", \"splits\": 3"), "'splits' is malformed"},
      {state_text(kGoodFields + ", \"splits\": [{\"view\": -1, \"forced\": false, \"regions\": []}]"), "'view'"},
      {state_text(kGoodFields + ", \"splits\": [{\"view\": 0, \"forced\": 1, \"regions\": []}]"), "'forced'"},
      {state_text(kGoodFields + ", \"splits\": [{\"view\": 0, \"forced\": false, \"regions\": [[0,0,16,16]]}]"),
       "2 to 65536 regions"},
      {state_text(kGoodFields + ", \"splits\": [{\"view\": 0, \"forced\": false, \"regions\": [[0,0,16,16],[16,0,16,8]]}]"),
       "an empty region"},
      {state_text(kGoodFields + ", \"splits\": [{\"view\": 0, \"forced\": false, \"regions\": [[0,0,16],[16,0,32,8]]}]"),
       "not [x0, y0, x1, y1]"},
      {state_text(kGoodFields + ", \"splits\": [{\"view\": 0, \"forced\": false, \"regions\": [[0,0,16,1e9],[16,0,32,8]]}]"),
       "corner"},
  };
  for (const auto& [text, expected] : cases) {
    INFO("state.json: " << text);
    write_text(dir / "state.json", text);
    CHECK_THAT(error_of(dir), Catch::Contains(state) && Catch::Contains(expected));
  }
  fs::remove(dir / "state.json");
  CHECK_THAT(error_of(dir), Catch::Contains(dir.string()) && Catch::Contains("cannot open state.json"));
}

TEST_CASE("checkpoint files: a missing, truncated, mis-sized, mistyped or non-finite array is refused by name",
          "[unit]") {
  SECTION("missing") {
    const fs::path dir = make_checkpoint("missing");
    fs::remove(dir / "quats_exp_avg.npy");
    CHECK_THAT(error_of(dir), Catch::Contains("quats_exp_avg.npy"));
  }
  SECTION("truncated") {
    const fs::path dir = make_checkpoint("truncated");
    fs::resize_file(dir / "sh_coeffs.npy", fs::file_size(dir / "sh_coeffs.npy") - 5);
    CHECK_THAT(error_of(dir), Catch::Contains("sh_coeffs.npy") && Catch::Contains("truncated"));
  }
  SECTION("a count the arrays do not hold (also a 2^40 count: nothing is allocated for it)") {
    const fs::path dir = make_checkpoint("count");
    write_text(dir / "state.json", state_text("\"step\": 4, \"gaussians\": 4, \"sh_degree\": 1, \"scene_scale\": 2.5"));
    CHECK_THAT(error_of(dir), Catch::Contains("means.npy") && Catch::Contains("shape (4, 3) for 4 Gaussians") &&
                                  Catch::Contains("shape (3, 3)"));
    write_text(dir / "state.json",
               state_text("\"step\": 4, \"gaussians\": 4294967295, \"sh_degree\": 1, \"scene_scale\": 2.5"));
    CHECK_THAT(error_of(dir), Catch::Contains("means.npy") && Catch::Contains("4294967295 Gaussians"));
  }
  SECTION("another SH degree than the arrays") {
    const fs::path dir = make_checkpoint("degree");
    write_text(dir / "state.json", state_text("\"step\": 4, \"gaussians\": 3, \"sh_degree\": 2, \"scene_scale\": 2.5"));
    CHECK_THAT(error_of(dir), Catch::Contains("sh_coeffs.npy") && Catch::Contains("shape (3, 27)"));
  }
  SECTION("wrong dtype") {
    const fs::path dir = make_checkpoint("dtype");
    std::vector<double> v(kRows * 3, 1.0);
    gss::write_npy((dir / "log_scales.npy").string(), {kRows, 3}, v.data());
    CHECK_THAT(error_of(dir), Catch::Contains("log_scales.npy") && Catch::Contains("<f8"));
  }
  SECTION("NaN and infinity") {
    for (const float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
      const fs::path dir = make_checkpoint("nan");
      std::vector<float> v(kRows, 0.f);
      v[1] = bad;
      gss::write_npy((dir / "opacity_exp_avg.npy").string(), {kRows}, v.data());
      CHECK_THAT(error_of(dir), Catch::Contains("opacity_exp_avg.npy") && Catch::Contains("NaN or infinite"));
    }
  }
}
