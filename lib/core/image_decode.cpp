// The decode of a capture's images (core/image_decode.h).
#include "core/image_decode.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstddef>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "gsscale/errors.h"

namespace gss {

void check_png_chunks(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  unsigned char sig[8];
  if (!f.read(reinterpret_cast<char*>(sig), 8)) return;
  static const unsigned char png_sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  if (!std::equal(sig, sig + 8, png_sig)) return;
  f.seekg(0, std::ios::end);
  const uint64_t file_size = static_cast<uint64_t>(f.tellg());
  uint64_t at = 8;
  while (at < file_size) {
    unsigned char head[8];  // 4-byte big-endian length, 4-byte type
    f.seekg(static_cast<std::streamoff>(at));
    if (file_size - at < 12 || !f.read(reinterpret_cast<char*>(head), 8))
      throw InputError("image '" + path + "': truncated PNG (chunk header at byte " + std::to_string(at) + ")");
    const uint64_t len = uint64_t(head[0]) << 24 | uint64_t(head[1]) << 16 | uint64_t(head[2]) << 8 | head[3];
    const std::string type(reinterpret_cast<const char*>(head + 4), 4);
    if (len > file_size - at - 12)
      throw InputError("image '" + path + "': corrupt PNG: chunk '" + type + "' at byte " + std::to_string(at) +
                       " claims " + std::to_string(len) + " bytes, the file has " +
                       std::to_string(file_size - at - 12) + " left");
    at += 12 + len;
    if (type == "IEND") return;
  }
}

void check_jpeg_headers(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  unsigned char soi[2];
  if (!f.read(reinterpret_cast<char*>(soi), 2) || soi[0] != 0xFF || soi[1] != 0xD8) return;
  f.seekg(0, std::ios::end);
  const uint64_t file_size = static_cast<uint64_t>(f.tellg());
  auto bad = [&](uint64_t at, const std::string& what) {
    throw InputError("image '" + path + "': corrupt JPEG: " + what + " at byte " + std::to_string(at));
  };
  // The markers as libjpeg's next_marker finds them: bytes that are not 0xFF before a marker are skipped,
  // not refused (libjpeg warns and goes on), fill bytes 0xFF are swallowed and FF 00 is stuffed data. A
  // segment behind such garbage is still read by the decoder, so it is checked here too.
  uint64_t at = 2;
  f.seekg(static_cast<std::streamoff>(at));
  auto next_byte = [&]() {
    const int c = f.get();
    if (c != std::char_traits<char>::eof()) ++at;
    return c;
  };
  for (;;) {
    int c;
    do c = next_byte();
    while (c != 0xFF && c != std::char_traits<char>::eof());
    do c = next_byte();
    while (c == 0xFF);
    if (c == std::char_traits<char>::eof()) return;  // no further marker: left to the decoder
    if (c == 0x00) continue;                          // stuffed zero, not a marker
    const unsigned char marker = static_cast<unsigned char>(c);
    const uint64_t marker_at = at - 2;  // the 0xFF before the marker byte
    if (marker == 0xD8 || marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no length
    if (marker == 0xD9 || marker == 0xDA) return;  // EOI, or SOS: the entropy-coded data follows
    unsigned char length[2];  // 2-byte big-endian length, which counts itself
    if (!f.read(reinterpret_cast<char*>(length), 2)) return;
    const uint64_t len = uint64_t(length[0]) << 8 | length[1];
    if (len < 2 || len > file_size - marker_at - 2) bad(marker_at, "a segment whose length runs past the end of the file");
    if (marker == 0xED) {
      // APP13 "Photoshop 3.0": OpenImageIO reads its IPTC block with the block's own 2-byte size at payload
      // byte 24 and never checks it against the segment (a heap over-read): the block must fit.
      const uint64_t payload = len - 2;
      std::string data(static_cast<size_t>(std::min<uint64_t>(payload, 26)), '\0');
      f.read(&data[0], static_cast<std::streamsize>(data.size()));
      // Even a short segment that begins like the signature is read as one (strcmp past its end).
      const std::string signature = "Photoshop 3.0";
      const size_t k = std::min(data.size(), signature.size());
      if (k > 0 && data.compare(0, k, signature, 0, k) == 0) {
        if (payload < 26) bad(marker_at, "a Photoshop APP13 segment of " + std::to_string(payload) + " bytes");
        const bool iptc = data.compare(14, 4, "8BIM") == 0 && uint8_t(data[18]) == 0x04 && uint8_t(data[19]) == 0x04;
        const uint64_t size = uint64_t(uint8_t(data[24])) << 8 | uint8_t(data[25]);
        if (iptc && 26 + size > payload)
          bad(marker_at, "an IPTC block claiming " + std::to_string(size) + " bytes in a " + std::to_string(payload) +
                      "-byte APP13 segment");
      }
    }
    at = marker_at + 2 + len;
    f.clear();
    f.seekg(static_cast<std::streamoff>(at));
  }
}

void check_image_headers(const std::string& path) {
  check_png_chunks(path);
  check_jpeg_headers(path);
}

std::pair<int, int> image_file_size(const std::string& path) {
  check_image_headers(path);
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw InputError("image '" + path + "': cannot open: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  const std::pair<int, int> wh{spec.width, spec.height};
  in->close();
  if (wh.first <= 0 || wh.second <= 0) throw InputError("image '" + path + "': empty or invalid dimensions");
  return wh;
}

void check_jpeg_complete(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  const std::vector<unsigned char> b((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  auto bad = [&](const std::string& what) { throw InputError("image '" + path + "': " + what); };
  if (b.size() < 4 || b[0] != 0xFF || b[1] != 0xD8) bad("not a JPEG (no start-of-image marker)");
  size_t i = 2;
  while (true) {
    while (i < b.size() && b[i] == 0xFF) ++i;  // fill bytes before a marker
    if (i >= b.size()) bad("truncated JPEG (no end-of-image marker after byte " + std::to_string(i) + ")");
    const unsigned char marker = b[i++];
    if (marker == 0xD9) return;                                          // EOI
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no length
    if (i + 2 > b.size()) bad("truncated JPEG (segment header at byte " + std::to_string(i) + ")");
    const size_t len = size_t(b[i]) << 8 | b[i + 1];
    if (len < 2 || i + len > b.size()) bad("truncated JPEG (segment at byte " + std::to_string(i) + ")");
    i += len;
    if (marker != 0xDA) continue;  // SOS: entropy-coded data follows, up to the next real marker
    while (true) {
      while (i < b.size() && b[i] != 0xFF) ++i;
      if (i + 1 >= b.size()) bad("truncated JPEG (image data ends at byte " + std::to_string(b.size()) + ")");
      const unsigned char next = b[i + 1];
      if (next == 0x00 || (next >= 0xD0 && next <= 0xD7) || next == 0xFF) {
        i += next == 0xFF ? 1 : 2;  // stuffed byte, restart marker, or fill
        continue;
      }
      ++i;  // at the marker's 0xFF: the outer loop reads it
      break;
    }
  }
}

bool has_jpeg_extension(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  return ext == ".jpg" || ext == ".jpeg" || ext == ".JPG" || ext == ".JPEG";
}

Image decode_training_image(const std::string& path, const AlphaHandling& opt) {
  // Ask for straight (unassociated) colour where the format stores it (PNG, TIFF), so compositing is
  // exact; formats that store premultiplied colour (EXR) say so through the same attribute.
  OIIO::ImageSpec config;
  config.attribute("oiio:UnassociatedAlpha", 1);
  check_image_headers(path);
  auto in = OIIO::ImageInput::open(path, &config);
  if (!in) throw InputError("image '" + path + "': cannot open: " + OIIO::geterror());
  if (std::string(in->format_name()) == "jpeg") check_jpeg_complete(path);
  const OIIO::ImageSpec& spec = in->spec();
  const int w = spec.width, h = spec.height, nch = spec.nchannels;
  if (w <= 0 || h <= 0 || nch <= 0) throw InputError("image '" + path + "': empty or invalid dimensions");
  std::vector<float> raw(static_cast<size_t>(w) * h * nch);  // [H, W, nch]
  if (!in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, raw.data())) {
    const std::string err = in->geterror();
    throw InputError("image '" + path + "': read failed: " + err);
  }
  int alpha_ch = spec.alpha_channel;
  if (alpha_ch < 0 && (nch == 2 || nch == 4)) alpha_ch = nch - 1;  // grey+alpha / RGBA without a tag
  const bool straight = spec.get_int_attribute("oiio:UnassociatedAlpha", 0) != 0;
  in->close();

  // Colour channels: the first three that are not alpha, or one grey channel replicated.
  int color[3];
  {
    int found = 0;
    for (int c = 0; c < nch && found < 3; ++c) {
      if (c != alpha_ch) color[found++] = c;
    }
    if (found == 0) throw InputError("image '" + path + "': has only an alpha channel");
    if (found < 3) color[1] = color[2] = color[0];
  }
  const bool mask = opt.mask;
  Image out;
  out.width = w;
  out.height = h;
  out.channels = mask ? 4 : 3;
  out.pixels.resize(static_cast<size_t>(w) * h * out.channels);
  const size_t n = static_cast<size_t>(w) * h;
  for (size_t i = 0; i < n; ++i) {
    const float* src = &raw[i * nch];
    float* dst = &out.pixels[i * out.channels];
    const float a = alpha_ch >= 0 ? std::clamp(src[alpha_ch], 0.0f, 1.0f) : 1.0f;
    for (int k = 0; k < 3; ++k) {
      const float v = src[color[k]];
      if (mask) {
        // Straight colour for the mask consumer; premultiplied data is divided back where alpha allows.
        dst[k] = (straight || alpha_ch < 0 || a <= 0.0f) ? v : v / a;
      } else {
        const float premul = straight ? v * a : v;
        dst[k] = premul + opt.background[k] * (1.0f - a);
      }
    }
    if (mask) dst[3] = a;
  }
  return out;
}

Image resize_area(const Image& src, int out_w, int out_h) {
  if (src.width <= 0 || src.height <= 0 || src.channels <= 0 || out_w <= 0 || out_h <= 0 ||
      src.pixels.size() != static_cast<size_t>(src.width) * src.height * src.channels) {
    throw Error("resize_area: invalid image or target size");
  }
  const int C = src.channels;
  // Per output index, the source taps and weights along one axis (weights sum to 1).
  struct Tap {
    int index;
    float weight;
  };
  auto taps_for = [](int in_n, int out_n) {
    std::vector<std::vector<Tap>> taps(out_n);
    const double scale = static_cast<double>(in_n) / out_n;
    for (int o = 0; o < out_n; ++o) {
      const double lo = o * scale, hi = (o + 1) * scale;
      for (int i = static_cast<int>(std::floor(lo)); i < std::min(in_n, static_cast<int>(std::ceil(hi))); ++i) {
        const double overlap = std::min(hi, i + 1.0) - std::max(lo, static_cast<double>(i));
        if (overlap > 1e-12) taps[o].push_back({i, static_cast<float>(overlap / scale)});
      }
    }
    return taps;
  };
  const auto tx = taps_for(src.width, out_w);
  const auto ty = taps_for(src.height, out_h);
  // Horizontal pass then vertical: tmp is [H_in, W_out, C].
  std::vector<float> tmp(static_cast<size_t>(src.height) * out_w * C, 0.0f);
  for (int y = 0; y < src.height; ++y) {
    for (int x = 0; x < out_w; ++x) {
      float* d = &tmp[(static_cast<size_t>(y) * out_w + x) * C];
      for (const Tap& t : tx[x]) {
        const float* s = &src.pixels[(static_cast<size_t>(y) * src.width + t.index) * C];
        for (int c = 0; c < C; ++c) d[c] += t.weight * s[c];
      }
    }
  }
  Image out;
  out.width = out_w;
  out.height = out_h;
  out.channels = C;
  out.pixels.assign(static_cast<size_t>(out_h) * out_w * C, 0.0f);  // [H_out, W_out, C]
  for (int y = 0; y < out_h; ++y) {
    for (const Tap& t : ty[y]) {
      const float* s = &tmp[static_cast<size_t>(t.index) * out_w * C];
      float* d = &out.pixels[static_cast<size_t>(y) * out_w * C];
      for (size_t k = 0; k < static_cast<size_t>(out_w) * C; ++k) d[k] += t.weight * s[k];
    }
  }
  return out;
}

}  // namespace gss
