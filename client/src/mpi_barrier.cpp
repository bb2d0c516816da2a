#include "gazecast/client/mpi_barrier.hpp"

#include <mpi.h>

#include <stdexcept>
#include <string>

#include "gazecast/common/log.hpp"
#include "mpi_wait.hpp"

namespace gazecast::client {

MpiEnvironment::MpiEnvironment(int& argc, char**& argv) {
  int provided = 0;
  if (MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS)
    throw std::runtime_error("MPI_Init_thread failed");
}
MpiEnvironment::~MpiEnvironment() { MPI_Finalize(); }

MpiCommunicator::MpiCommunicator() {
  auto* c = new MPI_Comm;
  MPI_Comm_dup(MPI_COMM_WORLD, c);
  comm_ = c;
  MPI_Comm_rank(*c, &rank_);
  MPI_Comm_size(*c, &size_);
}
MpiCommunicator::~MpiCommunicator() {
  auto* c = static_cast<MPI_Comm*>(comm_);
  MPI_Comm_free(c);
  delete c;
}

MpiSwapBarrier::MpiSwapBarrier(MpiCommunicator& comm, std::chrono::milliseconds timeout) : comm_(comm), timeout_(timeout) {}

// The agreement's collectives wait for the peers' frames to arrive and decode (milliseconds):
// few spins (with --oversubscribe every idle MPI_Test is also a sched_yield) and growing sleeps.
// The flip's barrier stays a tight poll, since how far apart the nodes flip is what it is for.
constexpr MpiPoll kAgreementPoll{4, std::chrono::microseconds(50), std::chrono::microseconds(500)};
constexpr MpiPoll kFlipPoll{20, std::chrono::microseconds(50), std::chrono::microseconds(50)};

void MpiSwapBarrier::wait(void* request, const char* what, bool flip) {
  auto* req = static_cast<MPI_Request*>(request);
  if (mpi_poll(*req, flip ? kFlipPoll : kAgreementPoll, timeout_)) return;
  log::error("swap barrier: ", what, " waited more than ", timeout_.count(), " ms for a peer; aborting the job");
  MPI_Abort(MPI_COMM_WORLD, 3);
}

std::vector<std::int64_t> MpiSwapBarrier::all_min(std::span<const std::int64_t> values) {
  std::vector<std::int64_t> in(values.begin(), values.end()), out(values.size());
  MPI_Request req;
  MPI_Iallreduce(in.data(), out.data(), static_cast<int>(in.size()), MPI_INT64_T, MPI_MIN,
                 *static_cast<MPI_Comm*>(comm_.native()), &req);
  wait(&req, "all_min");
  return out;
}

std::uint64_t MpiSwapBarrier::all_and(std::uint64_t mask) {
  std::uint64_t out = 0;
  MPI_Request req;
  MPI_Iallreduce(&mask, &out, 1, MPI_UINT64_T, MPI_BAND, *static_cast<MPI_Comm*>(comm_.native()), &req);
  wait(&req, "all_and");
  return out;
}

void MpiSwapBarrier::barrier() {
  MPI_Request req;
  MPI_Ibarrier(*static_cast<MPI_Comm*>(comm_.native()), &req);
  wait(&req, "barrier", true);
}

std::vector<std::vector<std::uint8_t>> MpiSwapBarrier::gather(std::span<const std::uint8_t> mine) {
  MPI_Comm comm = *static_cast<MPI_Comm*>(comm_.native());
  const int size = comm_.size();
  int n = static_cast<int>(mine.size());
  std::vector<int> sizes(static_cast<std::size_t>(size)), offsets(static_cast<std::size_t>(size), 0);
  MPI_Request req;
  MPI_Igather(&n, 1, MPI_INT, sizes.data(), 1, MPI_INT, 0, comm, &req);
  wait(&req, "gather");
  int total = 0;
  for (int r = 0; r < size; ++r) {
    offsets[static_cast<std::size_t>(r)] = total;
    total += sizes[static_cast<std::size_t>(r)];
  }
  std::vector<std::uint8_t> all(static_cast<std::size_t>(comm_.rank() == 0 ? total : 0));
  MPI_Igatherv(mine.data(), n, MPI_BYTE, all.data(), sizes.data(), offsets.data(), MPI_BYTE, 0, comm, &req);
  wait(&req, "gather");
  std::vector<std::vector<std::uint8_t>> out;
  if (comm_.rank() != 0) return out;
  for (int r = 0; r < size; ++r) {
    auto b = all.begin() + offsets[static_cast<std::size_t>(r)];
    out.emplace_back(b, b + sizes[static_cast<std::size_t>(r)]);
  }
  return out;
}

}  // namespace gazecast::client
