#include "core/npy.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "gsscale/errors.h"

namespace gss {
namespace {

constexpr char kMagic[6] = {'\x93', 'N', 'U', 'M', 'P', 'Y'};

struct DtypeInfo {
  char kind = 0;    // 'f', 'i', 'u', 'b'
  size_t size = 0;  // bytes per element
};

[[noreturn]] void fail(const std::string& path, const std::string& problem) {
  throw InputError("npy file '" + path + "': " + problem);
}

// Parses a numpy descr such as "<f4" or "|u1". Only little-endian (or byte-order-free) plain numbers.
bool parse_dtype(const std::string& descr, DtypeInfo& out) {
  if (descr.size() < 3) return false;
  const char order = descr[0];
  const char kind = descr[1];
  size_t size = 0;
  for (size_t i = 2; i < descr.size(); ++i) {
    if (!std::isdigit(static_cast<unsigned char>(descr[i]))) return false;
    size = size * 10 + static_cast<size_t>(descr[i] - '0');
    if (size > 16) return false;
  }
  bool size_ok = false;
  switch (kind) {
    case 'f': size_ok = size == 4 || size == 8; break;
    case 'i':
    case 'u': size_ok = size == 1 || size == 2 || size == 4 || size == 8; break;
    case 'b': size_ok = size == 1; break;
    default: return false;
  }
  if (!size_ok) return false;
  // '|' is numpy's "not applicable" order (1-byte types); '=' is native, little-endian on our hosts.
  const bool order_ok = order == '<' || order == '=' || (order == '|' && size == 1);
  if (!order_ok) return false;
  out.kind = kind;
  out.size = size;
  return true;
}

DtypeInfo dtype_or_throw(const std::string& descr) {
  DtypeInfo info;
  if (!parse_dtype(descr, info)) throw InputError("npy: unsupported dtype '" + descr + "'");
  return info;
}

// Value of key `key` in the header dict: returns the text after "'key':" with leading spaces skipped.
size_t find_value(const std::string& header, const std::string& key) {
  const std::string pattern = "'" + key + "'";
  size_t pos = header.find(pattern);
  if (pos == std::string::npos) return std::string::npos;
  pos = header.find(':', pos + pattern.size());
  if (pos == std::string::npos) return std::string::npos;
  ++pos;
  while (pos < header.size() && std::isspace(static_cast<unsigned char>(header[pos]))) ++pos;
  return pos;
}

void parse_header(const std::string& path, const std::string& header, NpyArray& out, bool& fortran) {
  // descr
  size_t pos = find_value(header, "descr");
  if (pos == std::string::npos || pos >= header.size() || (header[pos] != '\'' && header[pos] != '"'))
    fail(path, "header has no 'descr' string");
  const char quote = header[pos];
  const size_t end = header.find(quote, pos + 1);
  if (end == std::string::npos) fail(path, "unterminated 'descr' in header");
  out.dtype = header.substr(pos + 1, end - pos - 1);
  DtypeInfo info;
  if (!parse_dtype(out.dtype, info))
    fail(path, "unsupported dtype '" + out.dtype + "' (little-endian f4/f8/i1-i8/u1-u8/b1 only)");

  // fortran_order
  pos = find_value(header, "fortran_order");
  if (pos == std::string::npos) fail(path, "header has no 'fortran_order'");
  if (header.compare(pos, 4, "True") == 0) {
    fortran = true;
  } else if (header.compare(pos, 5, "False") == 0) {
    fortran = false;
  } else {
    fail(path, "bad 'fortran_order' value in header");
  }

  // shape: a tuple of non-negative integers, possibly empty "()" or "(n,)"
  pos = find_value(header, "shape");
  if (pos == std::string::npos || pos >= header.size() || header[pos] != '(')
    fail(path, "header has no 'shape' tuple");
  const size_t close = header.find(')', pos);
  if (close == std::string::npos) fail(path, "unterminated 'shape' tuple");
  out.shape.clear();
  size_t i = pos + 1;
  while (i < close) {
    const char ch = header[i];
    if (std::isspace(static_cast<unsigned char>(ch)) || ch == ',') {
      ++i;
      continue;
    }
    if (!std::isdigit(static_cast<unsigned char>(ch))) fail(path, "bad character in 'shape'");
    size_t v = 0;
    while (i < close && std::isdigit(static_cast<unsigned char>(header[i]))) {
      const size_t digit = static_cast<size_t>(header[i] - '0');
      if (v > (std::numeric_limits<size_t>::max() - digit) / 10) fail(path, "shape dimension overflows");
      v = v * 10 + digit;
      ++i;
    }
    out.shape.push_back(v);
  }
}

uint32_t read_le(const unsigned char* p, int n) {
  uint32_t v = 0;
  for (int i = n - 1; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

// Element i of `a` as the C++ type T (a is validated by dtype_or_throw beforehand).
template <typename T>
T element(const NpyArray& a, const DtypeInfo& info, size_t i) {
  const uint8_t* p = a.bytes.data() + i * info.size;
  switch (info.kind) {
    case 'f':
      if (info.size == 4) {
        float f;
        std::memcpy(&f, p, 4);
        return static_cast<T>(f);
      } else {
        double d;
        std::memcpy(&d, p, 8);
        return static_cast<T>(d);
      }
    case 'b': return static_cast<T>(p[0] != 0);
    case 'i':
      switch (info.size) {
        case 1: { int8_t v; std::memcpy(&v, p, 1); return static_cast<T>(v); }
        case 2: { int16_t v; std::memcpy(&v, p, 2); return static_cast<T>(v); }
        case 4: { int32_t v; std::memcpy(&v, p, 4); return static_cast<T>(v); }
        default: { int64_t v; std::memcpy(&v, p, 8); return static_cast<T>(v); }
      }
    default:  // 'u'
      switch (info.size) {
        case 1: return static_cast<T>(p[0]);
        case 2: { uint16_t v; std::memcpy(&v, p, 2); return static_cast<T>(v); }
        case 4: { uint32_t v; std::memcpy(&v, p, 4); return static_cast<T>(v); }
        default: { uint64_t v; std::memcpy(&v, p, 8); return static_cast<T>(v); }
      }
  }
}

template <typename T>
std::vector<T> convert(const NpyArray& a) {
  const DtypeInfo info = dtype_or_throw(a.dtype);
  const size_t n = a.count();
  if (a.bytes.size() != n * info.size) throw InputError("npy: byte count does not match shape");
  std::vector<T> out(n);
  for (size_t i = 0; i < n; ++i) out[i] = element<T>(a, info, i);
  return out;
}

std::string shape_text(const std::vector<size_t>& shape) {
  std::ostringstream s;
  s << '(';
  for (size_t i = 0; i < shape.size(); ++i) s << shape[i] << (shape.size() == 1 || i + 1 < shape.size() ? "," : "");
  s << ')';
  return s.str();
}

void write_any(const std::string& path, const std::vector<size_t>& shape, const char* descr,
               const void* data, size_t elem_size) {
  size_t n = 1;
  for (size_t d : shape) n *= d;
  std::string dict = std::string("{'descr': '") + descr + "', 'fortran_order': False, 'shape': " +
                     shape_text(shape) + ", }";
  // Pad with spaces so magic + version + length + header is a multiple of 64, ending in '\n'.
  const bool v2 = dict.size() + 1 + 10 > 65535;
  const size_t prefix = v2 ? 12 : 10;
  size_t total = prefix + dict.size() + 1;
  const size_t pad = (64 - total % 64) % 64;
  dict.append(pad, ' ');
  dict.push_back('\n');

  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw Error("npy: cannot open '" + tmp + "' for writing: " + std::strerror(errno));
    f.write(kMagic, 6);
    const char version[2] = {static_cast<char>(v2 ? 2 : 1), 0};
    f.write(version, 2);
    const size_t hlen = dict.size();
    const int len_bytes = v2 ? 4 : 2;
    for (int i = 0; i < len_bytes; ++i) f.put(static_cast<char>((hlen >> (8 * i)) & 0xff));
    f.write(dict.data(), static_cast<std::streamsize>(dict.size()));
    if (n > 0) f.write(static_cast<const char*>(data), static_cast<std::streamsize>(n * elem_size));
    f.close();
    if (!f) {
      const int err = errno;  // the failed write's reason (ENOSPC, EFBIG, EIO, ...)
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error("npy: write to '" + tmp + "' failed: " + std::strerror(err));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw Error("npy: cannot rename '" + tmp + "' to '" + path + "': " + ec.message());
  }
}

}  // namespace

size_t NpyArray::count() const {
  size_t n = 1;
  for (size_t d : shape) n *= d;
  return n;
}

std::vector<double> NpyArray::to_double() const { return convert<double>(*this); }
std::vector<float> NpyArray::to_float() const { return convert<float>(*this); }

std::vector<int64_t> NpyArray::to_int64() const {
  const DtypeInfo info = dtype_or_throw(dtype);
  if (info.kind == 'f') throw InputError("npy: dtype '" + dtype + "' is floating point, not an integer");
  if (info.kind == 'u' && info.size == 8) {
    std::vector<int64_t> out = convert<int64_t>(*this);
    // Values above INT64_MAX wrapped to negative: refuse rather than return wrong numbers.
    for (int64_t v : out)
      if (v < 0) throw InputError("npy: uint64 value does not fit int64");
    return out;
  }
  return convert<int64_t>(*this);
}

NpyArray read_npy(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) fail(path, "missing or not a regular file");
  const uintmax_t file_size = std::filesystem::file_size(path, ec);
  if (ec) fail(path, "cannot read file size");
  std::ifstream f(path, std::ios::binary);
  if (!f) fail(path, "cannot open");

  unsigned char pre[12];
  if (file_size < 10 || !f.read(reinterpret_cast<char*>(pre), 10)) fail(path, "truncated preamble");
  if (std::memcmp(pre, kMagic, 6) != 0) fail(path, "bad magic (not a .npy file)");
  const int major = pre[6];
  size_t header_len = 0;
  size_t header_start = 10;
  if (major == 1) {
    header_len = read_le(pre + 8, 2);
  } else if (major == 2 || major == 3) {
    if (file_size < 12 || !f.read(reinterpret_cast<char*>(pre + 10), 2)) fail(path, "truncated preamble");
    header_len = read_le(pre + 8, 4);
    header_start = 12;
  } else {
    fail(path, "unsupported format version " + std::to_string(major) + "." + std::to_string(pre[7]));
  }
  if (header_len > file_size - header_start) fail(path, "truncated header");
  std::string header(header_len, '\0');
  if (!f.read(header.data(), static_cast<std::streamsize>(header_len))) fail(path, "truncated header");

  NpyArray out;
  bool fortran = false;
  parse_header(path, header, out, fortran);
  if (fortran) fail(path, "fortran_order arrays are not supported (C order only)");

  DtypeInfo info;
  parse_dtype(out.dtype, info);
  const size_t available = static_cast<size_t>(file_size - header_start - header_len);
  // Check shape product and byte count against the file before allocating anything.
  // An array with a zero dimension is empty whatever the other dimensions say.
  const bool empty = std::find(out.shape.begin(), out.shape.end(), size_t{0}) != out.shape.end();
  size_t n = empty ? 0 : 1;
  for (size_t d : out.shape) {
    if (empty) break;
    if (n > available / d) {
      n = std::numeric_limits<size_t>::max();
      break;
    }
    n *= d;
  }
  if (n != std::numeric_limits<size_t>::max() && n > available / info.size) n = std::numeric_limits<size_t>::max();
  if (n == std::numeric_limits<size_t>::max() || n * info.size > available)
    fail(path, "truncated body: shape " + shape_text(out.shape) + " of " + out.dtype + " needs more than the " +
                   std::to_string(available) + " bytes present");
  const size_t nbytes = n * info.size;
  out.bytes.resize(nbytes);
  if (nbytes > 0 && !f.read(reinterpret_cast<char*>(out.bytes.data()), static_cast<std::streamsize>(nbytes)))
    fail(path, "truncated body");
  return out;
}

void write_npy(const std::string& path, const std::vector<size_t>& shape, const float* data) {
  write_any(path, shape, "<f4", data, sizeof(float));
}
void write_npy(const std::string& path, const std::vector<size_t>& shape, const double* data) {
  write_any(path, shape, "<f8", data, sizeof(double));
}
void write_npy(const std::string& path, const std::vector<size_t>& shape, const int32_t* data) {
  write_any(path, shape, "<i4", data, sizeof(int32_t));
}
void write_npy(const std::string& path, const std::vector<size_t>& shape, const int64_t* data) {
  write_any(path, shape, "<i8", data, sizeof(int64_t));
}
void write_npy(const std::string& path, const NpyArray& array) {
  const size_t n = array.count();
  write_any(path, array.shape, array.dtype.c_str(), array.bytes.data(), n ? array.bytes.size() / n : 0);
}

}  // namespace gss
