#pragma once
// Lockstep buffer swaps across the wall's display nodes. The collective operations the swap
// rule needs sit behind SwapBarrier, implemented by MPI (mpi_barrier.hpp) and by threads in one
// process (LocalSwapGroup, for tests). Every rank must call the same operations in the same
// order, as with MPI collectives.
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <vector>

namespace gazecast::client {

class SwapBarrier {
 public:
  virtual ~SwapBarrier() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // Element-wise minimum over all ranks.
  virtual std::vector<std::int64_t> all_min(std::span<const std::int64_t> values) = 0;
  // Bitwise AND over all ranks.
  virtual std::uint64_t all_and(std::uint64_t mask) = 0;
  // Returns when every rank has called it.
  virtual void barrier() = 0;
  // Every rank's bytes, in rank order, on rank 0 (empty elsewhere): the stitched wall picture.
  virtual std::vector<std::vector<std::uint8_t>> gather(std::span<const std::uint8_t> mine) = 0;
};

// The swap rule: a frame is shown on every node or on none. Each node offers the frames it has
// decoded and still holds (indices > last_shown); the nodes agree on the set every node holds
// and show the oldest of it that is at most `max_lag` frames behind the newest common frame: a
// short backlog (one node was briefly late) is shown in order, a longer one is skipped to stay
// live. `stop` when every node is done and no common frame is left.
struct SwapDecision {
  std::optional<std::int64_t> frame;
  bool stop = false;
};
inline constexpr int kSwapWindow = 64;  // frames a node can offer at once
SwapDecision agree_on_frame(SwapBarrier& barrier, std::int64_t last_shown, std::span<const std::int64_t> held,
                            bool done, int max_lag = 2);

// N ranks as N threads of one process.
class LocalSwapGroup {
 public:
  explicit LocalSwapGroup(int size);
  ~LocalSwapGroup();
  LocalSwapGroup(const LocalSwapGroup&) = delete;
  LocalSwapGroup& operator=(const LocalSwapGroup&) = delete;
  // The barrier that rank `r`'s thread uses (owned by the group).
  SwapBarrier& member(int r);

 private:
  friend class LocalMember;
  std::vector<std::int64_t> reduce(std::vector<std::int64_t> values, bool is_and);
  std::vector<std::vector<std::uint8_t>> gather(int rank, std::span<const std::uint8_t> mine);

  int size_;
  std::mutex mutex_;
  std::condition_variable cv_;
  int arrived_ = 0;
  std::uint64_t generation_ = 0;
  std::vector<std::int64_t> acc_, result_;
  std::vector<std::vector<std::uint8_t>> gathered_, gather_result_;
  std::vector<std::unique_ptr<SwapBarrier>> members_;
};

}  // namespace gazecast::client
