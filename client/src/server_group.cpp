#include "gazecast/client/server_group.hpp"

#include <mpi.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include "gazecast/client/mpi_barrier.hpp"
#include "gazecast/common/log.hpp"
#include "mpi_wait.hpp"

namespace gazecast::client {
namespace {

class SoloGroup final : public ServerGroup {
 public:
  int rank() const override { return 0; }
  int size() const override { return 1; }
  std::vector<std::uint8_t> broadcast(std::vector<std::uint8_t> v) override { return v; }
  std::vector<std::vector<std::uint8_t>> gather(std::span<const std::uint8_t> mine) override {
    return {std::vector<std::uint8_t>(mine.begin(), mine.end())};
  }
  std::vector<double> all_sum(std::vector<double> mine) override { return mine; }
  std::vector<double> all_gather(double mine) override { return {mine}; }
  std::vector<std::vector<std::uint8_t>> all_to_all(std::vector<std::vector<std::uint8_t>> to_each,
                                                    const std::vector<std::size_t>*) override {
    return to_each;
  }
  int first_failed(bool failed) override { return failed ? 0 : -1; }
  void abort_job(int) override {}
};

class MpiGroup final : public ServerGroup {
 public:
  MpiGroup(MpiCommunicator& comm, std::chrono::milliseconds timeout) : comm_(comm), timeout_(timeout) {}
  int rank() const override { return comm_.rank(); }
  int size() const override { return comm_.size(); }

  // One collective for a frame order (they are a few hundred bytes): a fixed-size message of
  // the length and the first bytes, a second one only for what did not fit. No barrier: the
  // frame's census (an all-sum after the render) already holds the ranks within a frame of each
  // other, so rank 0 may start its next render while another rank still sends.
  std::vector<std::uint8_t> broadcast(std::vector<std::uint8_t> v) override {
    constexpr std::size_t kInline = 2048;
    std::vector<std::uint8_t> head(kInline, 0);
    std::uint64_t n = v.size();
    if (comm_.rank() == 0) {
      std::memcpy(head.data(), &n, sizeof n);
      std::memcpy(head.data() + sizeof n, v.data(), std::min(v.size(), kInline - sizeof n));
    }
    MPI_Request req;
    MPI_Ibcast(head.data(), static_cast<int>(kInline), MPI_BYTE, 0, comm(), &req);
    wait(req, "broadcast");
    std::memcpy(&n, head.data(), sizeof n);
    const std::size_t inline_n = std::min<std::size_t>(n, kInline - sizeof n);
    if (comm_.rank() != 0) {
      v.assign(head.begin() + sizeof n, head.begin() + static_cast<std::ptrdiff_t>(sizeof n + inline_n));
      v.resize(n);
    }
    if (n > inline_n) {
      MPI_Ibcast(v.data() + inline_n, static_cast<int>(n - inline_n), MPI_BYTE, 0, comm(), &req);
      wait(req, "broadcast");
    }
    return v;
  }

  std::vector<std::vector<std::uint8_t>> gather(std::span<const std::uint8_t> mine) override {
    const int size = comm_.size();
    int n = static_cast<int>(mine.size());
    std::vector<int> sizes(static_cast<std::size_t>(size));
    MPI_Request req;
    MPI_Igather(&n, 1, MPI_INT, sizes.data(), 1, MPI_INT, 0, comm(), &req);
    wait(req, "gather");
    std::vector<int> offsets(static_cast<std::size_t>(size), 0);
    int total = 0;
    for (int r = 0; r < size; ++r) {
      offsets[static_cast<std::size_t>(r)] = total;
      total += sizes[static_cast<std::size_t>(r)];
    }
    std::vector<std::uint8_t> all(static_cast<std::size_t>(comm_.rank() == 0 ? total : 0));
    MPI_Igatherv(mine.data(), n, MPI_BYTE, all.data(), sizes.data(), offsets.data(), MPI_BYTE, 0, comm(), &req);
    wait(req, "gather");
    std::vector<std::vector<std::uint8_t>> out;
    if (comm_.rank() != 0) return out;
    for (int r = 0; r < size; ++r) {
      auto b = all.begin() + offsets[static_cast<std::size_t>(r)];
      out.emplace_back(b, b + sizes[static_cast<std::size_t>(r)]);
    }
    return out;
  }

  std::vector<double> all_sum(std::vector<double> mine) override {
    std::vector<double> sum(mine.size());
    MPI_Request req;
    MPI_Iallreduce(mine.data(), sum.data(), static_cast<int>(mine.size()), MPI_DOUBLE, MPI_SUM, comm(), &req);
    wait(req, "all-sum");
    return sum;
  }

  std::vector<double> all_gather(double mine) override {
    std::vector<double> all(static_cast<std::size_t>(comm_.size()));
    MPI_Request req;
    MPI_Iallgather(&mine, 1, MPI_DOUBLE, all.data(), 1, MPI_DOUBLE, comm(), &req);
    wait(req, "all-gather");
    return all;
  }

  std::vector<std::vector<std::uint8_t>> all_to_all(std::vector<std::vector<std::uint8_t>> to_each,
                                                    const std::vector<std::size_t>* from_each) override {
    const int size = comm_.size();
    to_each.resize(static_cast<std::size_t>(size));
    std::vector<int> send_n(static_cast<std::size_t>(size)), recv_n(static_cast<std::size_t>(size));
    for (int q = 0; q < size; ++q) send_n[static_cast<std::size_t>(q)] = static_cast<int>(to_each[static_cast<std::size_t>(q)].size());
    MPI_Request req;
    if (from_each && from_each->size() == static_cast<std::size_t>(size)) {
      for (int q = 0; q < size; ++q) recv_n[static_cast<std::size_t>(q)] = static_cast<int>((*from_each)[static_cast<std::size_t>(q)]);
    } else {
      MPI_Ialltoall(send_n.data(), 1, MPI_INT, recv_n.data(), 1, MPI_INT, comm(), &req);
      wait(req, "all-to-all sizes");
    }
    std::vector<int> send_off(static_cast<std::size_t>(size)), recv_off(static_cast<std::size_t>(size));
    std::vector<std::uint8_t> send, recv;
    for (int q = 0; q < size; ++q) {
      send_off[static_cast<std::size_t>(q)] = static_cast<int>(send.size());
      send.insert(send.end(), to_each[static_cast<std::size_t>(q)].begin(), to_each[static_cast<std::size_t>(q)].end());
      recv_off[static_cast<std::size_t>(q)] = static_cast<int>(recv.size());
      recv.resize(recv.size() + static_cast<std::size_t>(recv_n[static_cast<std::size_t>(q)]));
    }
    MPI_Ialltoallv(send.data(), send_n.data(), send_off.data(), MPI_BYTE, recv.data(), recv_n.data(), recv_off.data(),
                   MPI_BYTE, comm(), &req);
    wait(req, "all-to-all");
    std::vector<std::vector<std::uint8_t>> out(static_cast<std::size_t>(size));
    for (int q = 0; q < size; ++q) {
      auto b = recv.begin() + recv_off[static_cast<std::size_t>(q)];
      out[static_cast<std::size_t>(q)].assign(b, b + recv_n[static_cast<std::size_t>(q)]);
    }
    return out;
  }

  int first_failed(bool failed) override {
    int mine = failed ? comm_.rank() : comm_.size(), lowest = 0;
    MPI_Request req;
    MPI_Iallreduce(&mine, &lowest, 1, MPI_INT, MPI_MIN, comm(), &req);
    wait(req, "failure check");
    return lowest < comm_.size() ? lowest : -1;
  }
  void abort_job(int code) override { MPI_Abort(MPI_COMM_WORLD, code); }

 private:
  MPI_Comm comm() const { return *static_cast<MPI_Comm*>(comm_.native()); }
  // Sleeps soon and then longer: on a machine with fewer cores than processes a spinning rank
  // steals the core another rank renders on, and a rank that waits long (for the slower rank's
  // strip) waits for milliseconds, where 400 us more at its end matter little.
  void wait(MPI_Request& req, const char* what) {
    if (mpi_poll(req, MpiPoll{4, std::chrono::microseconds(50), std::chrono::microseconds(400)}, timeout_)) return;
    log::error(what, " waited more than ", timeout_.count(), " ms for another server rank; aborting the job");
    MPI_Abort(MPI_COMM_WORLD, 3);
  }
  MpiCommunicator& comm_;
  std::chrono::milliseconds timeout_;
};

}  // namespace

bool launched_by_mpirun() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK", "PMI_SIZE"})
    if (std::getenv(v)) return true;
  return false;
}

std::unique_ptr<ServerGroup> solo_server_group() { return std::make_unique<SoloGroup>(); }
std::unique_ptr<ServerGroup> mpi_server_group(MpiCommunicator& comm, std::chrono::milliseconds timeout) {
  return std::make_unique<MpiGroup>(comm, timeout);
}

std::vector<int> nodes_of_rank(int nodes, int ranks, int rank) {
  std::vector<int> out;
  for (int k = rank * nodes / ranks; k < (rank + 1) * nodes / ranks; ++k) out.push_back(k);
  return out;
}

int rank_of_node(int nodes, int ranks, int node) {
  for (int r = 0; r < ranks; ++r)
    if (node < (r + 1) * nodes / ranks) return r;
  return ranks - 1;
}

}  // namespace gazecast::client
