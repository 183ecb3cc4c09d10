#include "app_common.h"

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include <gsscale/errors.h>

namespace gss::app {

void add_device_option(CLI::App& app, std::string& device) {
  app.add_option("--device", device,
                 "OpenCL device: an index from gsscale-info or a substring of \"platform: device\" "
                 "(default: GSS_DEVICE, else the first GPU, else the first CPU device)");
}

void set_cpu_device_threads(int n) {
  if (n > 0) setenv("POCL_MAX_PTHREAD_COUNT", std::to_string(n).c_str(), 1);
}

int run(CLI::App& app, int argc, char** argv, const std::function<void()>& body) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    body();
    return 0;
  } catch (const gss::InputError& e) {
    std::fprintf(stderr, "%s: error: %s\n", app.get_name().c_str(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: error: %s\n", app.get_name().c_str(), e.what());
    return 1;
  }
}

}  // namespace gss::app
