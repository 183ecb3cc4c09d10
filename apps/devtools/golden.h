// Golden sets: folders of .npy arrays described by a manifest.json (the gsplat reference outputs in
// ../shared/data/golden and sets of the same format). compute_golden() reads a folder's inputs and
// cotangents, computes on the OpenCL device every array whose role is "output", "output/2D-input" or
// "gradient", and returns them by name, shaped as the manifest says. Two kinds exist, told apart by their
// cotangents: projection sets (cot_means2d, cot_conics, cot_depths, cot_colors per camera) and raster
// sets (cot_render, cot_alpha).
#pragma once
#include <map>
#include <string>
#include <vector>

#include "core/npy.h"
#include "runtime/context.h"

namespace gss {

struct GoldenEntry {
  std::string name, file, dtype, role;
  std::vector<size_t> shape;
};

struct GoldenManifest {
  std::string dir;
  std::string kind;  // "projection" or "raster"
  std::vector<GoldenEntry> arrays;
  const GoldenEntry* find(const std::string& name) const;
};

// Throws gss::InputError naming the folder and the problem (no manifest, malformed JSON, missing inputs).
GoldenManifest read_golden_manifest(const std::string& dir);

// Computed arrays by name. Throws gss::InputError when a required array is one gsscale does not know how to
// compute, or an input has an unexpected shape.
std::map<std::string, NpyArray> compute_golden(Context& ctx, const GoldenManifest& manifest);

}  // namespace gss
