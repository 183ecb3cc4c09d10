// The reduced-resolution copies of a capture's images (DatasetOptions::downscale > 1): their size, the
// folder they are written to (beside the originals, or a per-capture user cache when those folders are
// read-only), and the making of one copy. The rules: gsscale/dataset.h's header comment.
#pragma once
#include <string>
#include <vector>

namespace gss {

// Reduced size for a factor: round half up, so 657 / 2 -> 329 (what ImageMagick's -resize 50% gives).
int reduced_size(int full, int factor);

// The folder the missing copies (`names`, relative to `reduced_root`) are written under: `reduced_root`
// if every top folder they need there can be written, else $XDG_CACHE_HOME/gsscale/images/<hash of
// cache_key>. Throws gss::InputError (naming `dataset_dir` and both folders) when neither can be written.
std::string reduced_images_folder(const std::string& dataset_dir, const std::string& reduced_root,
                                  const std::vector<std::string>& names, const std::string& cache_key);

// Removes `path` unless it is an image of exactly w x h: a stale cache entry (other rounding, an older
// run) is remade, not trusted.
void remove_if_not_sized(const std::string& path, int w, int h);

// Reads `src`, area-resizes it to w x h and writes it to `dst` in the same format (all channels kept, so
// the reduced copy is a faithful stand-in for the original). A truncated JPEG throws gss::InputError.
void make_reduced_copy(const std::string& src, const std::string& dst, int w, int h);

}  // namespace gss
