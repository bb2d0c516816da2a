#pragma once
// The ranks of gazecast-server: `mpirun -np K gazecast-server ...` runs K of them, each making
// and sending its own share of the wall's nodes; a plain `gazecast-server` is a group of one
// without MPI at all. The collectives the server needs sit behind ServerGroup (every rank calls
// the same ones in the same order). MPI's are non-blocking ones polled with growing sleeps
// (src/mpi_wait.hpp), so a rank waiting for its peer leaves the CPU to the others' rendering, and a peer that
// stops answering ends the wait with one message and an aborted job instead of a hang.
#include <chrono>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

namespace gazecast::client {

class MpiCommunicator;

class ServerGroup {
 public:
  virtual ~ServerGroup() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // Rank 0's bytes to every rank (the argument is ignored elsewhere). Not a barrier: rank 0 may
  // go on before the others arrive (the frame loop's lockstep is the census after each render).
  virtual std::vector<std::uint8_t> broadcast(std::vector<std::uint8_t> from_rank0) = 0;
  // Every rank's bytes, in rank order, on rank 0 (empty elsewhere).
  virtual std::vector<std::vector<std::uint8_t>> gather(std::span<const std::uint8_t> mine) = 0;
  // The element-wise sum over every rank's vector (all of the same length), on every rank.
  virtual std::vector<double> all_sum(std::vector<double> mine) = 0;
  // Every rank's value, in rank order, on every rank.
  virtual std::vector<double> all_gather(double mine) = 0;
  // `to_each[q]` goes to rank q (size() entries; this rank's own entry is returned as it is);
  // returns what each rank sent to this one, in rank order.
  // `from_each` (optional): how many bytes each rank sends this one, when every rank knows it
  // already (the strip exchange): saves the collective that exchanges the sizes.
  virtual std::vector<std::vector<std::uint8_t>> all_to_all(std::vector<std::vector<std::uint8_t>> to_each,
                                                            const std::vector<std::size_t>* from_each = nullptr) = 0;
  // The lowest rank whose `failed` is true, or -1 when none failed.
  virtual int first_failed(bool failed) = 0;
  // A rank that cannot go on in the middle of a session (the others wait for it in a
  // collective): ends the whole job with a non-zero exit. Returns only for a group of one.
  virtual void abort_job(int code) = 0;
};

// True when this process was started by mpirun (Open MPI, MPICH or PMIx environment).
bool launched_by_mpirun();

std::unique_ptr<ServerGroup> solo_server_group();
// `timeout`: how long a collective may wait for a peer (a rank renders a whole frame between
// collectives, so this is much longer than the wall's).
std::unique_ptr<ServerGroup> mpi_server_group(MpiCommunicator& comm, std::chrono::milliseconds timeout = std::chrono::seconds(60));

// Sort-first split of `nodes` display nodes among `ranks`: rank r takes the contiguous nodes
// [r * nodes / ranks, (r + 1) * nodes / ranks) (raster order).
std::vector<int> nodes_of_rank(int nodes, int ranks, int rank);
int rank_of_node(int nodes, int ranks, int node);

}  // namespace gazecast::client
