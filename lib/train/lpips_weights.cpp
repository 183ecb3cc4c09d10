#include "train/lpips_weights.h"

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <type_traits>

#include "core/env.h"
#include "gsscale/errors.h"
#include "gsscale/evaluate.h"

namespace fs = std::filesystem;

namespace gss {
namespace {

constexpr char kMagic[8] = {'G', 'S', 'S', 'L', 'P', 'I', 'P', 'S'};
constexpr uint32_t kVersion = 1;

// zlib's CRC-32 (reflected polynomial 0xEDB88320), what the converter's zlib.crc32 writes.
uint32_t crc32(const unsigned char* data, size_t n) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) c = table[(c ^ data[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

// Values is std::vector<float> (reading fills it) or const std::vector<float> (writing).
template <typename Values>
struct Tensor {
  std::string name;
  std::vector<uint32_t> shape;
  Values* values;  // the LpipsWeights field
};

// The file's tensors in order, with the shapes the network needs.
template <typename Weights>
auto layout(Weights& w) {
  using Values = std::remove_reference_t<decltype(w.lin[0])>;
  std::vector<Tensor<Values>> t;
  for (int i = 0; i < 5; ++i) {
    const LpipsConvShape& c = kLpipsConvs[i];
    const uint32_t k = uint32_t(c.kernel), in = uint32_t(c.in), out = uint32_t(c.out);
    t.push_back({"AlexNet_0/Conv_" + std::to_string(i) + "/kernel", {k, k, in, out}, &w.kernel[i]});
    t.push_back({"AlexNet_0/Conv_" + std::to_string(i) + "/bias", {out}, &w.bias[i]});
  }
  for (int i = 0; i < 5; ++i)
    t.push_back(
        {"NetLinLayer_" + std::to_string(i) + "/Conv_0/kernel", {1, 1, uint32_t(kLpipsConvs[i].out), 1}, &w.lin[i]});
  return t;
}

size_t count(const std::vector<uint32_t>& shape) {
  size_t n = 1;
  for (uint32_t d : shape) n *= d;
  return n;
}

std::string shape_text(const std::vector<uint32_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + ")";
}

// Little-endian reads with bounds checks; running past the end means the file is truncated.
class Reader {
 public:
  Reader(const std::vector<unsigned char>& bytes, const std::string& path) : b_(bytes), path_(path) {}
  uint32_t u32() {
    need(4);
    const uint32_t v =
        uint32_t(b_[at_]) | uint32_t(b_[at_ + 1]) << 8 | uint32_t(b_[at_ + 2]) << 16 | uint32_t(b_[at_ + 3]) << 24;
    at_ += 4;
    return v;
  }
  std::string text(size_t n) {
    need(n);
    std::string s(reinterpret_cast<const char*>(b_.data() + at_), n);
    at_ += n;
    return s;
  }
  size_t at() const { return at_; }
  [[noreturn]] void fail(const std::string& what) const { throw InputError("LPIPS weights " + path_ + ": " + what); }

 private:
  void need(size_t n) const {
    if (b_.size() - at_ < n) fail("truncated header (" + std::to_string(b_.size()) + " bytes)");
  }
  const std::vector<unsigned char>& b_;
  std::string path_;
  size_t at_ = 0;
};

void put_u32(std::string& out, uint32_t v) {
  for (int k = 0; k < 4; ++k) out.push_back(char((v >> (8 * k)) & 0xFF));
}

}  // namespace

std::string lpips_weights_path() {
  if (std::string p = env_text("GSS_LPIPS_WEIGHTS"); !p.empty()) return p;
  const fs::path root = user_cache_dir();
  if (root.empty()) return {};
  return (root / "gsscale" / "lpips" / "alex-v0.1.bin").string();
}

LpipsWeights read_lpips_weights(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("LPIPS weights " + path + ": cannot open (" + std::strerror(errno) + ")");
  const std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError("LPIPS weights " + path + ": read failed");
  Reader r(bytes, path);
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    r.fail("not a gsscale LPIPS weights file (no GSSLPIPS magic)");
  r.text(sizeof kMagic);
  if (const uint32_t v = r.u32(); v != kVersion)
    r.fail("format version " + std::to_string(v) + ", this gsscale reads " + std::to_string(kVersion));
  LpipsWeights w;
  const auto want = layout(w);
  if (const uint32_t n = r.u32(); n != want.size())
    r.fail(std::to_string(n) + " tensors, expected " + std::to_string(want.size()));
  const uint32_t crc = r.u32();
  size_t values = 0;
  for (const auto& t : want) {
    const uint32_t name_len = r.u32();
    if (name_len > 256) r.fail("tensor name of " + std::to_string(name_len) + " bytes");
    const std::string name = r.text(name_len);
    if (name != t.name) r.fail("tensor '" + name + "' where " + t.name + " belongs");
    const uint32_t rank = r.u32();
    if (rank > 8) r.fail(t.name + " has rank " + std::to_string(rank));
    std::vector<uint32_t> shape(rank);
    for (uint32_t& d : shape) d = r.u32();
    if (shape != t.shape) r.fail(t.name + " has shape " + shape_text(shape) + ", expected " + shape_text(t.shape));
    values += count(shape);
  }
  const size_t payload = bytes.size() - r.at();
  if (payload != values * sizeof(float))
    r.fail((payload < values * sizeof(float) ? "truncated: " : "trailing bytes: ") + std::to_string(payload) +
           " bytes of values, expected " + std::to_string(values * sizeof(float)));
  const unsigned char* p = bytes.data() + r.at();
  if (crc32(p, payload) != crc) r.fail("checksum mismatch (the values are corrupt)");
  for (const auto& t : want) {
    std::vector<float>& v = *t.values;
    v.resize(count(t.shape));
    for (float& x : v) {  // little-endian float32, independent of the host's byte order
      const uint32_t u = uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
      std::memcpy(&x, &u, sizeof x);
      p += 4;
      if (!std::isfinite(x)) r.fail(t.name + " holds a non-finite value");
    }
  }
  for (int i = 0; i < 5; ++i)
    for (float x : w.lin[i])
      if (x < 0) r.fail("NetLinLayer_" + std::to_string(i) + " has a negative weight (LPIPS clamps them to >= 0)");
  return w;
}

void write_lpips_weights(const std::string& path, const LpipsWeights& weights) {
  const auto tensors = layout(weights);
  std::string header(kMagic, sizeof kMagic), payload;
  put_u32(header, kVersion);
  put_u32(header, uint32_t(tensors.size()));
  for (const auto& t : tensors) {
    if (t.values->size() != count(t.shape))
      throw Error("write_lpips_weights: " + t.name + " holds " + std::to_string(t.values->size()) +
                  " values, its shape " + shape_text(t.shape) + " needs " + std::to_string(count(t.shape)));
    for (float x : *t.values) {
      uint32_t u;
      std::memcpy(&u, &x, sizeof u);
      put_u32(payload, u);
    }
  }
  put_u32(header, crc32(reinterpret_cast<const unsigned char*>(payload.data()), payload.size()));
  for (const auto& t : tensors) {
    put_u32(header, uint32_t(t.name.size()));
    header += t.name;
    put_u32(header, uint32_t(t.shape.size()));
    for (uint32_t d : t.shape) put_u32(header, d);
  }
  std::ofstream out(path, std::ios::binary);
  out << header << payload;
  out.close();
  if (!out) throw Error("write_lpips_weights: cannot write " + path + ": " + std::strerror(errno));
}

}  // namespace gss
