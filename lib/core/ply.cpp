// PLY reader/writer for the Inria 3DGS layout, and the plain point-cloud reader (core/ply_points.h). The
// readers parse the header themselves (no PLY library) so that every failure can say which file and which
// property is at fault, and so that the element count is checked against the file size before anything
// is allocated. Both walk the vertex rows through read_vertices.
#include "gsscale/ply.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "core/bytes.h"
#include "core/ply_points.h"
#include "gsscale/errors.h"

namespace gss {
namespace {

enum class Format { Ascii, BinaryLittle, BinaryBig };

enum class ScalarType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

struct Property {
  std::string name;
  ScalarType type = ScalarType::Float32;
  bool is_list = false;
  size_t offset = 0;  // byte offset inside a binary row (scalar properties only)
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> properties;
  size_t stride = 0;  // bytes per binary row; meaningless if any property is a list
  bool has_list = false;
};

struct Header {
  Format format = Format::BinaryLittle;
  std::vector<Element> elements;
};

constexpr size_t kMaxHeaderBytes = 1 << 20;  // a real header is a few KB; stop reading garbage early

[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw InputError("PLY '" + path + "': " + problem);
}

bool parse_scalar_type(const std::string& s, ScalarType* out) {
  static const struct {
    const char* name;
    ScalarType type;
  } kTypes[] = {
      {"char", ScalarType::Int8},     {"int8", ScalarType::Int8},      {"uchar", ScalarType::UInt8},
      {"uint8", ScalarType::UInt8},   {"short", ScalarType::Int16},    {"int16", ScalarType::Int16},
      {"ushort", ScalarType::UInt16}, {"uint16", ScalarType::UInt16},  {"int", ScalarType::Int32},
      {"int32", ScalarType::Int32},   {"uint", ScalarType::UInt32},    {"uint32", ScalarType::UInt32},
      {"float", ScalarType::Float32}, {"float32", ScalarType::Float32}, {"double", ScalarType::Float64},
      {"float64", ScalarType::Float64},
  };
  for (const auto& t : kTypes) {
    if (s == t.name) {
      *out = t.type;
      return true;
    }
  }
  return false;
}

size_t type_size(ScalarType t) {
  switch (t) {
    case ScalarType::Int8:
    case ScalarType::UInt8: return 1;
    case ScalarType::Int16:
    case ScalarType::UInt16: return 2;
    case ScalarType::Int32:
    case ScalarType::UInt32:
    case ScalarType::Float32: return 4;
    case ScalarType::Float64: return 8;
  }
  return 0;
}

// Decodes one binary scalar at p; swap reverses the byte order for big-endian files.
double decode_scalar(const unsigned char* p, ScalarType t, bool swap) {
  unsigned char b[8];
  const size_t n = type_size(t);
  if (swap) {
    for (size_t i = 0; i < n; ++i) b[i] = p[n - 1 - i];
  } else {
    std::memcpy(b, p, n);
  }
  switch (t) {
    case ScalarType::Int8: { int8_t v; std::memcpy(&v, b, 1); return v; }
    case ScalarType::UInt8: { uint8_t v; std::memcpy(&v, b, 1); return v; }
    case ScalarType::Int16: { int16_t v; std::memcpy(&v, b, 2); return v; }
    case ScalarType::UInt16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
    case ScalarType::Int32: { int32_t v; std::memcpy(&v, b, 4); return v; }
    case ScalarType::UInt32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
    case ScalarType::Float32: { float v; std::memcpy(&v, b, 4); return v; }
    case ScalarType::Float64: { double v; std::memcpy(&v, b, 8); return v; }
  }
  return 0;
}

std::vector<std::string> split_words(const std::string& line) {
  std::istringstream ss(line);
  std::vector<std::string> words;
  std::string w;
  while (ss >> w) words.push_back(w);
  return words;
}

bool parse_count(const std::string& s, uint64_t* out) {
  if (s.empty() || s[0] == '-' || s[0] == '+') return false;
  errno = 0;
  char* end = nullptr;
  const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
  if (errno != 0 || end == s.c_str() || *end != '\0') return false;
  *out = v;
  return true;
}

// Reads the header from `in`, leaving it positioned at the first body byte.
Header read_header(std::istream& in, const std::string& path) {
  std::string line;
  size_t header_bytes = 0;
  auto next_line = [&]() -> bool {
    if (!std::getline(in, line)) return false;
    header_bytes += line.size() + 1;
    if (header_bytes > kMaxHeaderBytes) fail(path, "header longer than 1 MiB without end_header");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    return true;
  };

  // The magic is exactly "ply" on the first line; read it as raw bytes so a binary file is not
  // scanned for a newline first.
  char magic[4] = {0, 0, 0, 0};
  in.read(magic, 4);
  if (in.gcount() < 4 || std::memcmp(magic, "ply", 3) != 0 || (magic[3] != '\n' && magic[3] != '\r')) {
    fail(path, "not a PLY file (bad magic, expected 'ply' on the first line)");
  }
  header_bytes = 4;
  if (magic[3] == '\r' && in.peek() == '\n') in.get();

  Header header;
  bool have_format = false;
  for (;;) {
    if (!next_line()) fail(path, "header ends before end_header");
    const std::vector<std::string> w = split_words(line);
    if (w.empty()) continue;
    if (w[0] == "end_header") break;
    if (w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "format") {
      if (w.size() < 2) fail(path, "malformed format line '" + line + "'");
      if (w[1] == "ascii") header.format = Format::Ascii;
      else if (w[1] == "binary_little_endian") header.format = Format::BinaryLittle;
      else if (w[1] == "binary_big_endian") header.format = Format::BinaryBig;
      else fail(path, "unsupported format '" + w[1] + "'");
      if (w.size() >= 3 && w[2] != "1.0") fail(path, "unsupported PLY version '" + w[2] + "'");
      have_format = true;
    } else if (w[0] == "element") {
      Element e;
      if (w.size() != 3 || !parse_count(w[2], &e.count)) fail(path, "malformed element line '" + line + "'");
      e.name = w[1];
      header.elements.push_back(e);
    } else if (w[0] == "property") {
      if (header.elements.empty()) fail(path, "property before any element: '" + line + "'");
      Element& e = header.elements.back();
      Property p;
      if (w.size() == 5 && w[1] == "list") {
        ScalarType count_type, item_type;
        if (!parse_scalar_type(w[2], &count_type) || !parse_scalar_type(w[3], &item_type)) {
          fail(path, "unknown type in '" + line + "'");
        }
        p.is_list = true;
        p.name = w[4];
        e.has_list = true;
      } else if (w.size() == 3) {
        if (!parse_scalar_type(w[1], &p.type)) fail(path, "unknown property type '" + w[1] + "'");
        p.name = w[2];
        p.offset = e.stride;
        e.stride += type_size(p.type);
      } else {
        fail(path, "malformed property line '" + line + "'");
      }
      e.properties.push_back(p);
    } else {
      fail(path, "unexpected header line '" + line + "'");
    }
  }
  if (!have_format) fail(path, "header has no format line");
  return header;
}

// Property indices of the vertex element, in GaussianSet order.
struct Layout {
  int mean[3];
  int dc[3];
  std::vector<int> rest;  // [3 * (K - 1)], file order: channel-major
  int opacity;
  int scale[3];
  int rot[4];
};

Layout find_layout(const Element& vertex, const std::string& path, int* sh_degree) {
  auto find = [&](const std::string& name) -> int {
    for (size_t i = 0; i < vertex.properties.size(); ++i) {
      if (vertex.properties[i].name == name) {
        if (vertex.properties[i].is_list) fail(path, "property '" + name + "' is a list, expected a scalar");
        return static_cast<int>(i);
      }
    }
    fail(path, "missing vertex property '" + name + "'");
  };
  Layout L;
  const char* xyz[3] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) L.mean[i] = find(xyz[i]);
  for (int i = 0; i < 3; ++i) L.dc[i] = find(fmt::format("f_dc_{}", i));
  L.opacity = find("opacity");
  for (int i = 0; i < 3; ++i) L.scale[i] = find(fmt::format("scale_{}", i));
  for (int i = 0; i < 4; ++i) L.rot[i] = find(fmt::format("rot_{}", i));

  size_t rest_count = 0;
  for (const Property& p : vertex.properties) {
    if (p.name.rfind("f_rest_", 0) == 0) ++rest_count;
  }
  int degree = -1;
  for (int d = 0; d <= 3; ++d) {
    if (rest_count == static_cast<size_t>(3 * (sh_coeff_count(d) - 1))) degree = d;
  }
  if (degree < 0) {
    fail(path, fmt::format("has {} f_rest_* properties; expected 0, 9, 24 or 45 (SH degree 0..3)", rest_count));
  }
  for (size_t i = 0; i < rest_count; ++i) L.rest.push_back(find(fmt::format("f_rest_{}", i)));
  *sh_degree = degree;
  return L;
}

// Copies one decoded row (values indexed like the vertex properties) into Gaussian n.
void store_row(const std::vector<double>& row, const Layout& L, const Element& vertex, size_t n,
               const std::string& path, GaussianSet* g) {
  auto get = [&](int prop) -> float {
    // Range-check in double first: converting a double outside float's range is undefined behaviour.
    const double d = row[prop];
    if (!std::isfinite(d) || std::fabs(d) > static_cast<double>(std::numeric_limits<float>::max())) {
      fail(path, fmt::format("vertex {} property '{}' is {}", n, vertex.properties[prop].name,
                             std::isnan(d) ? "NaN" : "infinite or out of float range"));
    }
    return static_cast<float>(d);
  };
  for (int i = 0; i < 3; ++i) g->means[n * 3 + i] = get(L.mean[i]);
  for (int i = 0; i < 3; ++i) g->log_scales[n * 3 + i] = get(L.scale[i]);
  for (int i = 0; i < 4; ++i) g->quats[n * 4 + i] = get(L.rot[i]);
  g->opacity_logits[n] = get(L.opacity);
  const size_t K = static_cast<size_t>(sh_coeff_count(g->sh_degree));
  float* sh = &g->sh_coeffs[n * K * 3];  // [K, 3]
  for (int c = 0; c < 3; ++c) sh[c] = get(L.dc[c]);
  // File: f_rest_{c * (K - 1) + (k - 1)}; memory: sh[k * 3 + c].
  for (int c = 0; c < 3; ++c) {
    for (size_t k = 1; k < K; ++k) sh[k * 3 + c] = get(L.rest[c * (K - 1) + (k - 1)]);
  }
}

// Walks the vertex element of `path`: prepare(vertex) once the header is read and the element found (it
// checks the properties and sizes its output for vertex.count), then store(row, n) for every vertex n
// with that row's values as doubles, indexed like vertex.properties.
void read_vertices(const std::string& path, const std::function<void(const Element&)>& prepare,
                   const std::function<void(const std::vector<double>&, size_t)>& store) {
  std::error_code ec;
  const uintmax_t file_size = std::filesystem::file_size(path, ec);
  if (ec) fail(path, "cannot stat file: " + ec.message());
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open file for reading");

  const Header header = read_header(in, path);
  const std::streamoff body_start = in.tellg();
  if (body_start < 0) fail(path, "cannot determine header size");
  uint64_t remaining = file_size - static_cast<uint64_t>(body_start);

  // Binary bodies: skip whole elements that precede "vertex" (fixed-size rows only).
  const Element* vertex = nullptr;
  for (const Element& e : header.elements) {
    if (e.name == "vertex") {
      vertex = &e;
      break;
    }
    if (header.format == Format::Ascii) {
      fail(path, "element '" + e.name + "' before 'vertex' is not supported in ASCII files");
    }
    if (e.has_list) fail(path, "element '" + e.name + "' with list properties before 'vertex' is not supported");
    if (e.stride != 0 && e.count > remaining / e.stride) {
      fail(path, fmt::format("element '{}' count {} exceeds the file size", e.name, e.count));
    }
    const uint64_t skip = e.count * e.stride;
    in.seekg(static_cast<std::streamoff>(skip), std::ios::cur);
    remaining -= skip;
  }
  if (!vertex) fail(path, "no 'vertex' element");
  if (vertex->has_list) fail(path, "list properties in the vertex element are not supported");

  prepare(*vertex);
  const uint64_t count = vertex->count;
  const size_t nprops = vertex->properties.size();

  // Size check before allocating, so a corrupt or hostile count cannot trigger a huge allocation.
  if (header.format == Format::Ascii) {
    // Each ASCII value takes at least two bytes (a digit and a separator).
    const uint64_t min_row = 2 * static_cast<uint64_t>(nprops);
    if (count > remaining / min_row) {
      fail(path, fmt::format("vertex count {} is impossible for a body of {} bytes (truncated file or corrupt header)",
                             count, remaining));
    }
  } else {
    const uint64_t stride = vertex->stride;
    if (count > remaining / stride) {
      const std::string needed =
          count > std::numeric_limits<uint64_t>::max() / stride ? std::string("more") : fmt::format("{}", count * stride);
      fail(path, fmt::format("vertex count {} needs {} bytes but only {} remain after the header (truncated body or "
                             "corrupt count)", count, needed, remaining));
    }
    // When nothing follows the vertices, bytes beyond them mean the count is wrong (a file cut from a
    // larger one, or a header edited by hand): refuse rather than silently drop Gaussians.
    if (vertex == &header.elements.back() && count * stride != remaining) {
      fail(path, fmt::format("vertex count {} accounts for {} bytes but {} follow the header (wrong element count or "
                             "trailing data)", count, count * stride, remaining));
    }
  }
  std::vector<double> row(nprops);
  if (header.format == Format::Ascii) {
    std::string body(static_cast<size_t>(remaining), '\0');
    in.read(&body[0], static_cast<std::streamsize>(remaining));
    body.resize(static_cast<size_t>(in.gcount()));
    const char* p = body.c_str();
    for (size_t n = 0; n < count; ++n) {
      for (size_t i = 0; i < nprops; ++i) {
        char* end = nullptr;
        row[i] = std::strtod(p, &end);
        if (end == p) {
          while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') ++p;
          if (*p == '\0') {
            fail(path, fmt::format("truncated body: ended at vertex {} of {}", n, count));
          }
          fail(path, fmt::format("vertex {} property '{}' is not a number", n, vertex->properties[i].name));
        }
        p = end;
      }
      store(row, n);
    }
    while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') ++p;
    if (vertex == &header.elements.back() && *p != '\0') {
      fail(path, fmt::format("more values after the {} vertices the header declares (wrong element count or trailing "
                             "data)", count));
    }
  } else {
    const bool swap = (header.format == Format::BinaryBig) == host_is_little_endian();
    const size_t stride = vertex->stride;
    // Read in blocks of at most 1 MiB (and no more rows than there are): bounded extra memory, few syscalls.
    const size_t block_rows = std::max<size_t>(1, std::min<size_t>(static_cast<size_t>(count), (1 << 20) / stride));
    std::vector<unsigned char> block(block_rows * stride);
    for (size_t start = 0; start < count; start += block_rows) {
      const size_t rows = std::min<size_t>(block_rows, static_cast<size_t>(count) - start);
      in.read(reinterpret_cast<char*>(block.data()), static_cast<std::streamsize>(rows * stride));
      if (static_cast<size_t>(in.gcount()) != rows * stride) {
        fail(path, fmt::format("truncated body: read failed near vertex {}", start));
      }
      for (size_t r = 0; r < rows; ++r) {
        const unsigned char* base = &block[r * stride];
        for (size_t i = 0; i < nprops; ++i) {
          const Property& p = vertex->properties[i];
          row[i] = decode_scalar(base + p.offset, p.type, swap);
        }
        store(row, start + r);
      }
    }
  }
}

}  // namespace

GaussianSet read_ply(const std::string& path) {
  GaussianSet g;
  Layout layout;
  const Element* vertex = nullptr;
  read_vertices(
      path,
      [&](const Element& v) {
        vertex = &v;
        layout = find_layout(v, path, &g.sh_degree);
      },
      [&](const std::vector<double>& row, size_t n) {
        // Sized at the first row, once read_vertices has checked the count against the file size.
        if (n == 0) g.resize(static_cast<size_t>(vertex->count));
        store_row(row, layout, *vertex, n, path, &g);
      });
  return g;
}

PointCloud read_ply_points(const std::string& path) {
  PointCloud cloud;
  int xyz[3] = {0, 0, 0}, rgb[3] = {0, 0, 0};
  const Element* vertex = nullptr;
  read_vertices(
      path,
      [&](const Element& v) {
        vertex = &v;
        auto find = [&](const char* name, bool colour) {
          for (size_t i = 0; i < v.properties.size(); ++i) {
            if (v.properties[i].name != name) continue;
            if (colour && v.properties[i].type != ScalarType::UInt8)
              fail(path, std::string("point colour '") + name + "' must be uchar (0..255)");
            return static_cast<int>(i);
          }
          fail(path, std::string("missing vertex property '") + name + "' (a point cloud needs x y z red green blue)");
        };
        const char* axes[3] = {"x", "y", "z"};
        const char* colours[3] = {"red", "green", "blue"};
        for (int a = 0; a < 3; ++a) xyz[a] = find(axes[a], false);
        for (int c = 0; c < 3; ++c) rgb[c] = find(colours[c], true);
      },
      [&](const std::vector<double>& row, size_t n) {
        if (n == 0) {  // sized once the count has been checked against the file size
          cloud.xyz.resize(static_cast<size_t>(vertex->count));
          cloud.rgb.resize(static_cast<size_t>(vertex->count));
        }
        for (int a = 0; a < 3; ++a) {
          const double d = row[size_t(xyz[a])];
          if (!std::isfinite(d) || std::fabs(d) > static_cast<double>(std::numeric_limits<float>::max()))
            fail(path, fmt::format("point {} coordinate '{}' is not a finite float", n,
                                   vertex->properties[size_t(xyz[a])].name));
          cloud.xyz[n][size_t(a)] = static_cast<float>(d);
        }
        for (int c = 0; c < 3; ++c) {
          // uchar in a binary body is 0..255 by construction; ASCII text can say anything.
          const double d = row[size_t(rgb[c])];
          if (!(d >= 0 && d <= 255) || d != std::floor(d))
            fail(path, fmt::format("point {} colour '{}' is not a whole number in 0..255", n,
                                   vertex->properties[size_t(rgb[c])].name));
          cloud.rgb[n][size_t(c)] = static_cast<uint8_t>(d);
        }
      });
  return cloud;
}

void write_ply(const std::string& path, const GaussianSet& g) {
  const size_t n = g.size();
  if (g.sh_degree < 0 || g.sh_degree > 3) {
    throw Error(fmt::format("write_ply '{}': SH degree {} outside 0..3", path, g.sh_degree));
  }
  const size_t K = static_cast<size_t>(sh_coeff_count(g.sh_degree));
  if (g.means.size() != n * 3 || g.log_scales.size() != n * 3 || g.quats.size() != n * 4 ||
      g.sh_coeffs.size() != n * K * 3) {
    throw Error(fmt::format("write_ply '{}': inconsistent GaussianSet array sizes for N = {}", path, n));
  }

  std::ostringstream hdr;
  hdr << "ply\nformat binary_little_endian 1.0\nelement vertex " << n << "\n";
  for (const char* name : {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"}) {
    hdr << "property float " << name << "\n";
  }
  for (size_t i = 0; i < 3 * (K - 1); ++i) hdr << "property float f_rest_" << i << "\n";
  hdr << "property float opacity\n";
  for (int i = 0; i < 3; ++i) hdr << "property float scale_" << i << "\n";
  for (int i = 0; i < 4; ++i) hdr << "property float rot_" << i << "\n";
  hdr << "end_header\n";

  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error("write_ply '" + path + "': cannot open '" + tmp + "' for writing");
    const std::string h = hdr.str();
    out.write(h.data(), static_cast<std::streamsize>(h.size()));

    const size_t floats_per_row = 3 + 3 + 3 * K + 1 + 3 + 4;
    const bool little = host_is_little_endian();
    std::vector<float> row(floats_per_row);
    std::vector<unsigned char> bytes;
    bytes.reserve(std::min<size_t>(n, 4096) * floats_per_row * 4);
    auto flush = [&]() {
      out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
      bytes.clear();
    };
    for (size_t i = 0; i < n; ++i) {
      size_t o = 0;
      for (int c = 0; c < 3; ++c) row[o++] = g.means[i * 3 + c];
      for (int c = 0; c < 3; ++c) row[o++] = 0.0f;  // normals: unused by 3DGS
      const float* sh = &g.sh_coeffs[i * K * 3];    // [K, 3]
      for (int c = 0; c < 3; ++c) row[o++] = sh[c];
      for (int c = 0; c < 3; ++c) {
        for (size_t k = 1; k < K; ++k) row[o++] = sh[k * 3 + c];  // channel-major in the file
      }
      row[o++] = g.opacity_logits[i];
      for (int c = 0; c < 3; ++c) row[o++] = g.log_scales[i * 3 + c];
      for (int c = 0; c < 4; ++c) row[o++] = g.quats[i * 4 + c];
      const size_t at = bytes.size();
      bytes.resize(at + floats_per_row * 4);
      std::memcpy(&bytes[at], row.data(), floats_per_row * 4);
      if (!little) {
        for (size_t f = 0; f < floats_per_row; ++f) std::reverse(&bytes[at + f * 4], &bytes[at + f * 4 + 4]);
      }
      if (bytes.size() >= (1 << 20)) flush();
    }
    flush();
    out.close();
    if (!out) {
      const int err = errno;  // the failed write's reason (ENOSPC, EFBIG, EIO, ...)
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error("write_ply '" + path + "': write to '" + tmp + "' failed: " + std::strerror(err));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ec2;
    std::filesystem::remove(tmp, ec2);
    throw Error("write_ply '" + path + "': rename from '" + tmp + "' failed: " + ec.message());
  }
}

}  // namespace gss
