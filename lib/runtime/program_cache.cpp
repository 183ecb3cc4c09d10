#include "runtime/program_cache.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

#include "core/bytes.h"
#include "core/env.h"
#include "runtime/cl_check.h"
#include "runtime/kernel_sources.h"

namespace gss {
namespace {

std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return {};
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string build_log(cl_program program, cl_device_id device) {
  size_t n = 0;
  if (clGetProgramBuildInfo(program, device, CL_PROGRAM_BUILD_LOG, 0, nullptr, &n) != CL_SUCCESS) return {};
  std::string log(n, '\0');
  clGetProgramBuildInfo(program, device, CL_PROGRAM_BUILD_LOG, n, log.data(), nullptr);
  while (!log.empty() && (log.back() == '\0' || log.back() == '\n')) log.pop_back();
  return log;
}

}  // namespace

namespace {
std::mutex extra_sources_mutex;
std::vector<const std::vector<KernelSource>*> extra_sources;
}  // namespace

void add_kernel_sources(const std::vector<KernelSource>& more) {
  std::lock_guard<std::mutex> lock(extra_sources_mutex);
  if (std::find(extra_sources.begin(), extra_sources.end(), &more) == extra_sources.end())
    extra_sources.push_back(&more);
}

const KernelSource* find_kernel_source(std::string_view name) {
  for (const KernelSource& s : embedded_kernel_sources())
    if (s.name == name) return &s;
  std::lock_guard<std::mutex> lock(extra_sources_mutex);
  for (const std::vector<KernelSource>* table : extra_sources)
    for (const KernelSource& s : *table)
      if (s.name == name) return &s;
  return nullptr;
}

ProgramCache::ProgramCache(cl_context context, const DeviceInfo& device) : context_(context), device_(device) {}

std::filesystem::path ProgramCache::cache_dir() {
  if (const std::string d = env_text("GSS_CACHE_DIR"); !d.empty()) return d;
  const std::filesystem::path user = user_cache_dir();
  return user.empty() ? user : user / "gsscale";
}

std::string ProgramCache::source_text(const std::string& file) const {
  // GSS_KERNEL_DIR points at cl/ to edit kernels without rebuilding the library.
  if (const std::string dir = env_text("GSS_KERNEL_DIR"); !dir.empty()) {
    const std::string text = read_file(std::filesystem::path(dir) / file);
    if (text.empty()) throw Error("GSS_KERNEL_DIR=" + dir + ": cannot read " + file);
    return text;
  }
  if (const KernelSource* s = find_kernel_source(file)) return std::string(s->text);
  throw Error("no embedded OpenCL source named " + file);
}

std::string ProgramCache::expanded_source(const std::string& file, std::set<std::string>& included) const {
  std::istringstream in(source_text(file));
  std::string out = "#line 1 \"" + file + "\"\n", line;
  const std::string directive = "#include \"";
  for (int number = 1; std::getline(in, line); ++number) {
    if (line.compare(0, directive.size(), directive) != 0) {
      out += line + "\n";
      continue;
    }
    const size_t end = line.find('"', directive.size());
    if (end == std::string::npos) throw Error(file + ":" + std::to_string(number) + ": malformed #include");
    const std::string name = line.substr(directive.size(), end - directive.size());
    if (included.insert(name).second) out += expanded_source(name, included);
    out += "#line " + std::to_string(number + 1) + " \"" + file + "\"\n";
  }
  return out;
}

cl_program ProgramCache::get(const std::string& file, const std::string& options) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string key = file + "\n" + options;
  if (auto it = programs_.find(key); it != programs_.end()) return it->second.get();

  std::set<std::string> included{"common.cl", file};
  const std::string source = expanded_source("common.cl", included) + expanded_source(file, included);
  const std::string full_options = options + " -cl-std=CL1.2";
  const uint64_t h = fnv1a(source, fnv1a(full_options, fnv1a(device_.label + "\n" + device_.driver_version)));
  const std::filesystem::path dir = cache_dir();
  const std::filesystem::path path =
      dir.empty() ? std::filesystem::path() : dir / (file.substr(0, file.find('.')) + "-" + hex64(h) + ".bin");

  ClProgram program;
  if (!path.empty() && !env_flag("GSS_NO_KERNEL_CACHE")) program = load_binary(path, full_options);
  if (program) {
    ++binary_loads_;
  } else {
    program = build_from_source(source, full_options, file);
    ++source_builds_;
    if (!path.empty()) store_binary(program.get(), path);
  }
  cl_program raw = program.get();
  programs_.emplace(key, std::move(program));
  return raw;
}

ClProgram ProgramCache::build_from_source(const std::string& source, const std::string& options,
                                          const std::string& file) {
  const char* text = source.c_str();
  const size_t length = source.size();
  cl_int err = CL_SUCCESS;
  ClProgram program(clCreateProgramWithSource(context_, 1, &text, &length, &err));
  GSS_CL_CHECK(err);
  cl_device_id dev = device_.id;
  const cl_int status = clBuildProgram(program.get(), 1, &dev, options.c_str(), nullptr, nullptr);
  if (status != CL_SUCCESS)
    throw ClError("building OpenCL program " + file + " for " + device_.label + " failed (" +
                      cl_error_name(status) + "), options \"" + options + "\"; build log:\n" +
                      build_log(program.get(), dev),
                  status);
  return program;
}

ClProgram ProgramCache::load_binary(const std::filesystem::path& path, const std::string& options) {
  const std::string bytes = read_file(path);
  if (bytes.empty()) return {};
  const unsigned char* data = reinterpret_cast<const unsigned char*>(bytes.data());
  const size_t length = bytes.size();
  cl_int binary_status = CL_SUCCESS, err = CL_SUCCESS;
  cl_device_id dev = device_.id;
  ClProgram program(clCreateProgramWithBinary(context_, 1, &dev, &length, &data, &binary_status, &err));
  // A truncated or foreign file fails here or at build: then it is rebuilt from source and overwritten.
  if (err != CL_SUCCESS || binary_status != CL_SUCCESS || !program) return {};
  if (clBuildProgram(program.get(), 1, &dev, options.c_str(), nullptr, nullptr) != CL_SUCCESS) return {};
  return program;
}

void ProgramCache::store_binary(cl_program program, const std::filesystem::path& path) {
  size_t size = 0;
  if (clGetProgramInfo(program, CL_PROGRAM_BINARY_SIZES, sizeof size, &size, nullptr) != CL_SUCCESS || size == 0)
    return;
  std::vector<unsigned char> binary(size);
  unsigned char* ptr = binary.data();
  if (clGetProgramInfo(program, CL_PROGRAM_BINARIES, sizeof ptr, &ptr, nullptr) != CL_SUCCESS) return;
  // The disk cache is an optimisation: failing to write it is not an error.
  std::error_code ec;
  std::filesystem::create_directories(path.parent_path(), ec);
  if (ec) return;
  const std::filesystem::path tmp = path.string() + ".tmp" + std::to_string(std::rand());
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out.write(reinterpret_cast<const char*>(binary.data()), static_cast<std::streamsize>(size))) {
      out.close();
      std::filesystem::remove(tmp, ec);
      return;
    }
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) std::filesystem::remove(tmp, ec);
}

}  // namespace gss
