// gss::app::MpiWorld (mpi_world.h): the only file that calls MPI.
#include "mpi_world.h"

#include <algorithm>
#include <cstdlib>
#include <string>

#include <gsscale/errors.h>

#ifdef GSS_HAVE_MPI
// The C API only (we link MPI::MPI_C): keep mpi.h from declaring the deprecated C++ bindings.
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace gss::app {
namespace {

// The number of processes a launcher started (OpenMPI, MPICH/Slurm's PMI, PMIx), or 0 when none did.
int launched_size() {
  for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"}) {
    const char* v = std::getenv(name);
    if (v && *v) return std::max(1, std::atoi(v));
  }
  if (const char* v = std::getenv("PMIX_RANK"); v && *v) return 1;  // PMIx without a size: still launched
  return 0;
}

}  // namespace

MpiWorld::MpiWorld(int* argc, char*** argv) {
  const int launched = launched_size();
  if (launched == 0) return;
#ifdef GSS_HAVE_MPI
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  launched_ = true;
#else
  (void)argc;
  (void)argv;
  if (launched > 1)
    throw InputError("started as one of " + std::to_string(launched) +
                     " processes by an MPI launcher, but this build has no MPI (each copy would train every cell); "
                     "rebuild with libopenmpi-dev installed, or run without mpirun");
#endif
}

MpiWorld::~MpiWorld() {
#ifdef GSS_HAVE_MPI
  if (launched_) MPI_Finalize();
#endif
}

void MpiWorld::barrier() {
#ifdef GSS_HAVE_MPI
  if (launched_) MPI_Barrier(MPI_COMM_WORLD);
#endif
}

void MpiWorld::abort(int code) {
#ifdef GSS_HAVE_MPI
  if (launched_ && size_ > 1) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  (void)code;
}

std::vector<int64_t> MpiWorld::all_gather(int64_t value) {
  std::vector<int64_t> out(size_t(size_), value);
#ifdef GSS_HAVE_MPI
  if (launched_) MPI_Allgather(&value, 1, MPI_INT64_T, out.data(), 1, MPI_INT64_T, MPI_COMM_WORLD);
#endif
  return out;
}

std::vector<std::string> MpiWorld::all_gather(const std::string& value) {
  std::vector<std::string> out(size_t(size_), value);
#ifdef GSS_HAVE_MPI
  if (!launched_) return out;
  const std::vector<int64_t> lengths = all_gather(int64_t(value.size()));
  std::vector<int> counts(static_cast<size_t>(size_)), offsets(static_cast<size_t>(size_));
  int total = 0;
  for (int k = 0; k < size_; ++k) {
    counts[size_t(k)] = int(lengths[size_t(k)]);
    offsets[size_t(k)] = total;
    total += counts[size_t(k)];
  }
  std::string all(size_t(total), '\0');
  MPI_Allgatherv(value.data(), int(value.size()), MPI_CHAR, &all[0], counts.data(), offsets.data(), MPI_CHAR,
                 MPI_COMM_WORLD);
  for (int k = 0; k < size_; ++k) out[size_t(k)] = all.substr(size_t(offsets[size_t(k)]), size_t(counts[size_t(k)]));
#endif
  return out;
}

}  // namespace gss::app
