// The MPI job this process belongs to, behind the few operations scale-out training needs (rank, size,
// barrier, gathering one number from every rank). MPI is initialised only when a launcher (mpirun,
// srun) started the process, so a plain run never touches the MPI runtime; a build without MPI
// (GSS_HAVE_MPI unset) is a world of one, and refuses to run under a launcher that started several copies.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace gss::app {

class MpiWorld {
 public:
  // Reads the launcher's environment; MPI_Init_thread (funneled: only the main thread calls MPI) when set.
  // Throws gss::InputError when several copies were launched but this build has no MPI.
  MpiWorld(int* argc, char*** argv);
  ~MpiWorld();  // MPI_Finalize
  MpiWorld(const MpiWorld&) = delete;
  MpiWorld& operator=(const MpiWorld&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool launched() const { return launched_; }  // started by a launcher (with MPI initialised)

  void barrier();
  // Ends every rank of the job with `code` (MPI_Abort): for a failure outside the collective phases,
  // where the other ranks would wait for this one forever. A no-op in a world of one.
  void abort(int code);
  // Every rank's `value`, indexed by rank, on every rank (collective: every rank must call it).
  std::vector<int64_t> all_gather(int64_t value);
  std::vector<std::string> all_gather(const std::string& value);

 private:
  int rank_ = 0, size_ = 1;
  bool launched_ = false;
};

}  // namespace gss::app
