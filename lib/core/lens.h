// Lens distortion for undistortion on load: the OpenCV radial-tangential model (COLMAP's SIMPLE_RADIAL,
// RADIAL and OPENCV; nerfstudio's OPENCV, whose k3 and k4 are further radial terms), the pinhole camera
// COLMAP's image_undistorter would choose for it, and the resampling of an image into that camera. Which
// camera models map onto it: core/colmap.h (colmap_lens) and train/transforms_source.cpp (nerfstudio).
#pragma once
#include "gsscale/image.h"

namespace gss {

// Intrinsics in pixels; distortion of normalised camera coordinates (x/z, y/z) with r^2 = x^2 + y^2:
// radial factor 1 + k1 r^2 + k2 r^4 + k3 r^6 + k4 r^8, tangential p1, p2 in OpenCV's convention.
struct LensParams {
  double fx = 0, fy = 0, cx = 0, cy = 0, k1 = 0, k2 = 0, k3 = 0, k4 = 0, p1 = 0, p2 = 0;
  int width = 0, height = 0;
};

// True when any distortion coefficient is non-zero (a lens that needs undistorting).
bool is_distorted(const LensParams& lens);

// Undistorted normalised (u, v) -> distorted normalised coordinates.
void distort(const LensParams& lens, double u, double v, double* ud, double* vd);

// The inverse of distort() (Newton's method).
void undistort(const LensParams& lens, double ud, double vd, double* u, double* v);

// The pinhole camera COLMAP's image_undistorter picks with blank_pixels = 0 (same focal lengths, the
// frame scaled so that the undistorted borders just cover it).
LensParams undistorted_pinhole(const LensParams& lens);

// Resamples `src` (taken with `lens`) into the pinhole camera `pinhole`, bilinear, clamped at the border.
Image undistort_image(const Image& src, const LensParams& lens, const LensParams& pinhole);

}  // namespace gss
