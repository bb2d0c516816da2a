#pragma once
// MPI for the wall: the environment (MPI_Init_thread / MPI_Finalize) and a communicator of our
// own (a duplicate of MPI_COMM_WORLD, freed on destruction), both RAII; and the SwapBarrier that
// runs on it. Collectives are non-blocking ones polled with sleeps (growing ones while the nodes
// agree on a frame, short ones at the flip: src/mpi_wait.hpp), so a node waiting for its peers
// leaves the CPU to the decode threads and the server's renderers, and a peer that stops answering ends the wait
// with an error instead of a hang. mpi.h stays out of this header.
#include <chrono>
#include <memory>

#include "gazecast/client/swap_barrier.hpp"

namespace gazecast::client {

class MpiEnvironment {
 public:
  MpiEnvironment(int& argc, char**& argv);  // MPI_THREAD_FUNNELED: only the main thread calls MPI
  ~MpiEnvironment();
  MpiEnvironment(const MpiEnvironment&) = delete;
  MpiEnvironment& operator=(const MpiEnvironment&) = delete;
};

class MpiCommunicator {
 public:
  MpiCommunicator();  // duplicates MPI_COMM_WORLD
  ~MpiCommunicator();
  MpiCommunicator(const MpiCommunicator&) = delete;
  MpiCommunicator& operator=(const MpiCommunicator&) = delete;
  int rank() const { return rank_; }
  int size() const { return size_; }
  void* native() const { return comm_; }  // an MPI_Comm, opaque here

 private:
  void* comm_ = nullptr;
  int rank_ = 0;
  int size_ = 1;
};

class MpiSwapBarrier final : public SwapBarrier {
 public:
  // `timeout`: how long a collective may wait for the slowest peer before the job is aborted.
  explicit MpiSwapBarrier(MpiCommunicator& comm, std::chrono::milliseconds timeout = std::chrono::seconds(20));
  int rank() const override { return comm_.rank(); }
  int size() const override { return comm_.size(); }
  std::vector<std::int64_t> all_min(std::span<const std::int64_t> values) override;
  std::uint64_t all_and(std::uint64_t mask) override;
  void barrier() override;
  std::vector<std::vector<std::uint8_t>> gather(std::span<const std::uint8_t> mine) override;

 private:
  void wait(void* request, const char* what, bool flip = false);
  MpiCommunicator& comm_;
  std::chrono::milliseconds timeout_;
};

}  // namespace gazecast::client
