// The deterministic "aerial city" capture of `gsscale-bench offload`: SfM points on the ground and on the
// roofs and walls of a grid of box buildings over a wide flat area, PINHOLE cameras on a low aerial grid
// looking down at an oblique angle (each sees a few percent of the points), and PNG targets rendered by
// z-buffered point splatting of the same points. Written as a COLMAP capture (sparse/0 + images/).
#pragma once
#include <cstdint>
#include <string>

namespace gss::bench {

struct CitySceneOptions {
  size_t points = 1000000;
  int width = 320, height = 240;
  int grid = 8;            // grid x grid cameras
  double extent = 400;     // the city is [-extent/2, extent/2]^2 (scene units)
  double altitude = 90;    // camera height above the ground
  double tilt_deg = 30;    // from nadir
  double hfov_deg = 60;
  uint32_t seed = 11;
};

struct CitySceneInfo {
  size_t points = 0;
  int views = 0;
  double seconds = 0;
  double mean_projected_fraction = 0;  // points in front of each camera and inside its image, averaged
  double min_projected_fraction = 0, max_projected_fraction = 0;
};

// Writes the capture into `dir` (which must exist and be empty).
CitySceneInfo write_city_scene(const std::string& dir, const CitySceneOptions& o);

}  // namespace gss::bench
