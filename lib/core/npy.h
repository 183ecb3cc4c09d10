// NumPy .npy files (format 1.0/2.0/3.0, little-endian, C order): the exchange format of the golden data.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace gss {

struct NpyArray {
  std::string dtype;           // numpy descr: "<f4", "<f8", "<i4", "<i8", "|u1", "|b1", ...
  std::vector<size_t> shape;
  std::vector<uint8_t> bytes;  // raw little-endian element data, C order

  size_t count() const;  // product of shape (1 for a scalar)
  // Converted copies; throw gss::InputError for dtypes that do not convert.
  std::vector<double> to_double() const;
  std::vector<float> to_float() const;
  std::vector<int64_t> to_int64() const;
};

// Throws gss::InputError naming the file on a missing file, bad magic, unsupported dtype/order or a
// truncated body. Never allocates more than the file holds.
NpyArray read_npy(const std::string& path);

// Atomic writes (temp file in the same folder, then rename). Throw gss::Error on I/O failure.
void write_npy(const std::string& path, const std::vector<size_t>& shape, const float* data);
void write_npy(const std::string& path, const std::vector<size_t>& shape, const double* data);
void write_npy(const std::string& path, const std::vector<size_t>& shape, const int32_t* data);
void write_npy(const std::string& path, const std::vector<size_t>& shape, const int64_t* data);
void write_npy(const std::string& path, const NpyArray& array);

}  // namespace gss
