#include "app_common.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <utility>

#include <gsscale/errors.h>

#if defined(__linux__)
#include <unistd.h>
#endif

namespace gss::app {

void add_device_option(CLI::App& app, std::string& device) {
  app.add_option("--device", device,
                 "OpenCL device: an index from gsscale-info or a substring of \"platform: device\" "
                 "(default: GSS_DEVICE, else the first GPU, else the first CPU device)");
}

namespace {

// Replaces every `from` in `s` with `to`.
void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
}

}  // namespace

std::string in_flag_terms(std::string message) {
  static const std::pair<const char*, const char*> kFlags[] = {
      {"TrainConfig::iterations", "--iterations"},
      {"TrainConfig::sh_degree", "--sh-degree"},
      {"TrainConfig::test_every", "--test-every"},
      {"TrainConfig::offload", "--offload"},
      {"TrainConfig::random_init_points", "--init-points"},
      {"TrainConfig::device_budget", "--device-budget"},
      {"DatasetOptions::images_dir", "--images"},
      {"DatasetOptions::undistort", "--undistort"},
      {"SynthOptions::width x height", "--size"},
      {"SynthOptions::views", "--views"},
      {"SynthOptions::blocks", "--blocks"},
      {"SynthOptions::out_dir", "--out"},
      {"SynthOptions::force", "--force"},
      {"SynthOptions::effects", "--effects"},
      {"PartitionOptions::cells", "--partition"},
      {"PartitionOptions::margin", "--partition-margin"},
      {"PartitionOptions::visibility", "--partition-visibility"},
      {"device_spec=", "--device="},
  };
  for (const auto& [field, flag] : kFlags) {
    replace_all(message, std::string(field) + " = ", std::string(flag) + " ");
    replace_all(message, field, flag);
  }
  return message;
}

void set_cpu_device_threads(int n) {
  if (n > 0) setenv("POCL_MAX_PTHREAD_COUNT", std::to_string(n).c_str(), 1);
}

void prefer_passive_openmp_wait(char** argv) {
#if defined(__linux__)
  if (std::getenv("OMP_WAIT_POLICY") || std::getenv("GOMP_SPINCOUNT")) return;  // the user's choice
  // Under valgrind (its preload in LD_PRELOAD) the new image would run outside the tool.
  const char* preload = std::getenv("LD_PRELOAD");
  if (preload && std::strstr(preload, "vgpreload")) return;
  setenv("OMP_WAIT_POLICY", "passive", 1);
  execv("/proc/self/exe", argv);  // returns only on failure: then the run goes on with OpenMP's default
#else
  (void)argv;
#endif
}

int run(CLI::App& app, int argc, char** argv, const std::function<void()>& body) {
  prefer_passive_openmp_wait(argv);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    body();
    return 0;
  } catch (const gss::InputError& e) {
    std::fprintf(stderr, "%s: error: %s\n", app.get_name().c_str(), in_flag_terms(e.what()).c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", app.get_name().c_str(), in_flag_terms(e.what()).c_str());
    return 1;
  }
}

}  // namespace gss::app
