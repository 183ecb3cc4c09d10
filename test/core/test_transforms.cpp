// The Blender / nerfstudio transforms parsers (core/transforms.h), on text alone: fields, defaults,
// path normalisation, the split lists, every refusal naming the file and the field, and the axis
// conversion against a hand computation.
#include <catch2/catch.hpp>

#include <array>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "core/transforms.h"
#include "gsscale/errors.h"
#include "support/input_error.h"

namespace {

using gss::test::require_input_error;

// A Blender camera at (0, -4, 0) looking along +Y at the origin with +Z up. In OpenGL camera axes its
// columns are: +X (right) = world +X, +Y (up) = world +Z, +Z (backwards) = world -Y.
const char* kLookingAlongY = "[[1,0,0,0],[0,0,-1,-4],[0,1,0,0],[0,0,0,1]]";

std::string blender_json(const std::string& frames, const std::string& angle = "0.9272952180016122") {
  return "{\"camera_angle_x\": " + angle + ", \"frames\": [" + frames + "]}";
}

std::string frame(const std::string& path, const std::string& matrix = kLookingAlongY, const std::string& extra = "") {
  return "{\"file_path\": \"" + path + "\", \"transform_matrix\": " + matrix + extra + "}";
}

std::array<double, 3> apply(const std::array<float, 16>& m, const std::array<double, 3>& p) {
  std::array<double, 3> out{};
  for (int r = 0; r < 3; ++r) out[r] = m[r * 4] * p[0] + m[r * 4 + 1] * p[1] + m[r * 4 + 2] * p[2] + m[r * 4 + 3];
  return out;
}

}  // namespace

TEST_CASE("transforms: a Blender file gives its angle, frames and .png paths", "[unit]") {
  const gss::BlenderTransforms t = gss::parse_blender_transforms(
      blender_json(frame("./train/r_0") + "," + frame("train/sub/../r_1.jpg") + "," + frame("./r_2.5")), "tt.json");
  CHECK(t.camera_angle_x == Approx(0.9272952180016122));
  REQUIRE(t.frames.size() == 3);
  CHECK(t.frames[0].file_path == "train/r_0.png");
  CHECK(t.frames[1].file_path == "train/r_1.jpg");  // an extension already there is kept
  CHECK(t.frames[2].file_path == "r_2.5.png");      // ".5" is no image extension
  CHECK(t.frames[0].camera_to_world[3 * 4 + 3] == 1.0);
  CHECK(t.frames[0].camera_to_world[1 * 4 + 3] == -4.0);
}

TEST_CASE("transforms: the OpenGL camera-to-world becomes an OpenCV world-to-camera viewmat", "[unit]") {
  const gss::BlenderTransforms t = gss::parse_blender_transforms(blender_json(frame("a")), "tt.json");
  const std::array<float, 16> v = gss::viewmat_from_opengl(t.frames[0].camera_to_world);
  // By hand: the camera sits at (0, -4, 0); a world point 1 right of and 0.5 above the origin is 4 ahead,
  // 1 to the right and 0.5 up, i.e. OpenCV camera coordinates (1, -0.5, 4).
  const auto p = apply(v, {1, 0, 0.5});
  CHECK(p[0] == Approx(1.0));
  CHECK(p[1] == Approx(-0.5));
  CHECK(p[2] == Approx(4.0));
  const auto centre = apply(v, {0, -4, 0});
  for (double c : centre) CHECK(c == Approx(0.0).margin(1e-6));
  CHECK(v[12] == 0.0f);
  CHECK(v[15] == 1.0f);
  // A rotated, translated camera: the viewmat inverts the flipped camera-to-world exactly.
  const double c = std::cos(0.7), s = std::sin(0.7);
  const std::array<double, 16> m = {c, 0, s, 1.5, 0, 1, 0, -2, -s, 0, c, 0.25, 0, 0, 0, 1};
  const std::array<float, 16> w = gss::viewmat_from_opengl(m);
  // Camera axis k (flipped for Y and Z) maps back to the unit vector along camera k.
  const double sign[3] = {1, -1, -1};
  for (int k = 0; k < 3; ++k) {
    const auto q = apply(w, {1.5 + sign[k] * m[0 * 4 + k], -2 + sign[k] * m[1 * 4 + k], 0.25 + sign[k] * m[2 * 4 + k]});
    for (int r = 0; r < 3; ++r) CHECK(q[r] == Approx(r == k ? 1.0 : 0.0).margin(1e-6));
  }
}

TEST_CASE("transforms: bad Blender files name the file and the field", "[unit]") {
  using gss::parse_blender_transforms;
  const std::string f = "cap/transforms_train.json";
  require_input_error([&] { parse_blender_transforms("{\"frames\": [" + frame("a") + "]}", f); },
                  {f, "camera_angle_x: missing"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a"), "\"wide\""), f); },
                  {f, "camera_angle_x: expected a number"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a"), "3.5"), f); }, {"camera_angle_x", "(0, pi)"});
  require_input_error([&] { parse_blender_transforms(blender_json(""), f); }, {f, "frames: empty"});
  require_input_error([&] { parse_blender_transforms("{\"camera_angle_x\": 0.5, \"frames\": {}}", f); },
                  {"frames: expected an array"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a") + "," + frame("b", "[[1,0,0,0],[0,1,0,0],[0,0,1,0]]")), f); },
                  {f, "frames[1].transform_matrix: expected 4x4 numbers"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a", "[[1,0,0,0],[0,1,0,0],[0,0,1,\"x\"],[0,0,0,1]]")), f); },
                  {"frames[0].transform_matrix: expected 4x4 numbers (row 2, column 3 is string)"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a", "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]")), f); },
                  {"frames[0].transform_matrix: the last row is not 0 0 0 1"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a", "[[2,0,0,0],[0,2,0,0],[0,0,2,0],[0,0,0,1]]")), f); },
                  {"frames[0].transform_matrix", "not a rotation"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a", "[[-1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]")), f); },
                  {"not a rotation"});  // a mirror
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a", "[[1,0,0,1e300],[0,1,0,0],[0,0,1,0],[0,0,0,1]]")), f); },
                  {"frames[0].transform_matrix: row 0, column 3 is out of range"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a", "[[1,0,0,NaN],[0,1,0,0],[0,0,1,0],[0,0,0,1]]")), f); },
                  {f, "non-finite number (NaN)"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a", "[[1,0,0,1e999],[0,1,0,0],[0,0,1,0],[0,0,0,1]]")), f); },
                  {f, "not valid JSON"});
  require_input_error([&] { parse_blender_transforms(blender_json("{\"transform_matrix\": " + std::string(kLookingAlongY) + "}"), f); },
                  {"frames[0].file_path: missing"});
  require_input_error([&] { parse_blender_transforms(blender_json("{\"file_path\": 3, \"transform_matrix\": " + std::string(kLookingAlongY) + "}"), f); },
                  {"frames[0].file_path: expected a string"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("/etc/passwd")), f); }, {"frames[0].file_path", "absolute"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("../other/r_0")), f); },
                  {"frames[0].file_path", "not a file inside the capture folder"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("")), f); }, {"frames[0].file_path: empty path"});
  require_input_error([&] { parse_blender_transforms(blender_json(frame("a") + "," + frame("./a.png")), f); },
                  {"frames[1].file_path: 'a.png' is also frames[0]'s image"});
  require_input_error([&] { parse_blender_transforms(blender_json("7"), f); }, {"frames[0]: expected an object"});
  require_input_error([&] { parse_blender_transforms("[1, 2]", f); }, {f, "expected a JSON object"});
  require_input_error([&] { parse_blender_transforms("{\"camera_angle_x\": 0.5,", f); }, {f, "not valid JSON"});
}

TEST_CASE("transforms: nerfstudio intrinsics come from the frame, else from the file", "[unit]") {
  const std::string text = R"({
    "fl_x": 100, "fl_y": 101, "cx": 31.5, "cy": 24, "w": 64, "h": 48.0, "applied_transform": [[1,0,0,0]],
    "frames": [
      {"file_path": "./images/a.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "images/b.png", "fl_x": 90, "w": 32, "h": 24, "cx": 16, "cy": 12,
       "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,2],[0,0,0,1]]}
    ]})";
  const gss::NerfstudioTransforms t = gss::parse_nerfstudio_transforms(text, "transforms.json");
  REQUIRE(t.frames.size() == 2);
  const gss::NerfstudioCamera& a = t.frames[0].camera;
  const gss::NerfstudioCamera& b = t.frames[1].camera;
  CHECK(t.frames[0].pose.file_path == "images/a.png");
  CHECK(a.model == "PINHOLE");  // no distortion keys anywhere
  CHECK(a.fx == 100);
  CHECK(a.fy == 101);
  CHECK(a.cx == 31.5);
  CHECK(a.width == 64);
  CHECK(a.height == 48);
  CHECK(b.fx == 90);
  CHECK(b.fy == 101);
  CHECK(b.width == 32);
  CHECK(b.cy == 12);
  CHECK_FALSE(t.has_split);
  CHECK(t.ply_file_path.empty());
  CHECK(t.frames[1].pose.camera_to_world[2 * 4 + 3] == 2.0);
}

TEST_CASE("transforms: nerfstudio distortion, camera model, split lists and points", "[unit]") {
  const std::string text = R"({
    "fl_x": 100, "fl_y": 100, "cx": 32, "cy": 24, "w": 64, "h": 48, "k1": -0.1, "p2": 0.001,
    "ply_file_path": "./sparse_pc.ply",
    "train_filenames": ["images/a.png", "./images/c.png"], "val_filenames": ["images/b.png"],
    "frames": [
      {"file_path": "images/a.png", "k1": -0.2, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "images/b.png", "distortion_params": [0.01, 0.02, 0.03, 0.04, 0.05, 0.06],
       "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "images/c.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}
    ]})";
  const gss::NerfstudioTransforms t = gss::parse_nerfstudio_transforms(text, "transforms.json");
  CHECK(t.frames[0].camera.model == "OPENCV");  // distortion keys present, no camera_model
  CHECK(t.frames[0].camera.k1 == -0.2);
  CHECK(t.frames[0].camera.p2 == 0.001);
  CHECK(t.frames[2].camera.k1 == -0.1);
  CHECK(t.frames[1].camera.k3 == 0.03);
  CHECK(t.frames[1].camera.p1 == 0.05);
  CHECK(t.has_split);
  CHECK(t.train_files == std::vector<std::string>{"images/a.png", "images/c.png"});
  CHECK(t.test_files == std::vector<std::string>{"images/b.png"});  // val_filenames without a test list
  CHECK(t.ply_file_path == "sparse_pc.ply");
}

TEST_CASE("transforms: bad nerfstudio files name the file and the field", "[unit]") {
  using gss::parse_nerfstudio_transforms;
  const std::string f = "cap/transforms.json";
  const std::string pose = R"("transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]])";
  auto doc = [&](const std::string& globals, const std::string& frame0) {
    return "{" + globals + (globals.empty() ? "" : ", ") + R"("frames": [{"file_path": "images/a.png", )" + pose +
           (frame0.empty() ? "" : ", " + frame0) + R"(}, {"file_path": "images/b.png", )" + pose + "}]}";
  };
  const std::string intr = R"("fl_x": 100, "fl_y": 100, "cx": 32, "cy": 24, "w": 64, "h": 48)";
  CHECK_NOTHROW(parse_nerfstudio_transforms(doc(intr, ""), f));
  require_input_error([&] { parse_nerfstudio_transforms(doc(R"("fl_y": 100, "cx": 32, "cy": 24, "w": 64, "h": 48)", R"("fl_x": 9)"), f); },
                  {f, "frames[1].fl_x: missing (neither the frame nor the file gives it)"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr, R"("w": 64.5)"), f); },
                  {"frames[0].w: expected a positive whole number of pixels"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr, R"("h": 0)"), f); }, {"frames[0].h"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr, R"("fl_y": -5)"), f); },
                  {"frames[0].fl_y: the focal length must be positive"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr, R"("cx": "32")"), f); }, {"frames[0].cx: expected a number"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr + R"(, "k1": true)", ""), f); }, {f, "k1: expected a number"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr, R"("distortion_params": [1, 2])"), f); },
                  {"frames[0].distortion_params: expected 6 numbers"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr + R"(, "camera_model": "FISH")", ""), f); },
                  {f, "camera_model: unknown model 'FISH'"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr + R"(, "train_filenames": ["images/a.png"])", ""), f); },
                  {f, "test_filenames: missing"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr + R"(, "test_filenames": ["images/a.png"])", ""), f); },
                  {f, "train_filenames: missing"});
  require_input_error([&] {
    parse_nerfstudio_transforms(doc(intr + R"(, "train_filenames": ["images/a.png"], "test_filenames": ["images/x.png"])", ""), f);
  }, {"test_filenames[0]: 'images/x.png' is no frame's file_path"});
  require_input_error([&] {
    parse_nerfstudio_transforms(doc(intr + R"(, "train_filenames": ["images/a.png"], "test_filenames": ["./images/a.png"])", ""), f);
  }, {"test_filenames[0]: 'images/a.png' is also in train_filenames"});
  require_input_error([&] {
    parse_nerfstudio_transforms(doc(intr + R"(, "train_filenames": ["images/a.png", "images/a.png"], "test_filenames": [])", ""), f);
  }, {"train_filenames[1]: 'images/a.png' is listed twice"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr + R"(, "train_filenames": "images/a.png", "test_filenames": [])", ""), f); },
                  {"train_filenames: expected an array"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr + R"(, "ply_file_path": "../x.ply")", ""), f); },
                  {"ply_file_path", "not a file inside the capture folder"});
  require_input_error([&] { parse_nerfstudio_transforms(doc(intr, R"("transform_matrix": [[1,0,0],[0,1,0],[0,0,1]])"), f); },
                  {"frames[0].transform_matrix: expected 4x4 numbers"});
  require_input_error([&] { parse_nerfstudio_transforms("{" + intr + R"(, "frames": []})", f); }, {f, "frames: empty"});
  require_input_error([&] { parse_nerfstudio_transforms("{" + intr + "}", f); }, {f, "frames: missing"});
}
