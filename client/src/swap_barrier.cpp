#include "gazecast/client/swap_barrier.hpp"

#include <algorithm>
#include <bit>
#include <stdexcept>
#include <vector>

namespace gazecast::client {

SwapDecision agree_on_frame(SwapBarrier& b, std::int64_t last_shown, std::span<const std::int64_t> held, bool done,
                            int max_lag) {
  std::int64_t newest = -1;
  for (std::int64_t f : held)
    if (f > last_shown) newest = std::max(newest, f);
  // One collective in the usual case: with the minimum of the newest frames and the done flags
  // go the window's "held" flags (1 or 0 each: their minimum is the AND) for the window that
  // starts after the last shown frame, which every node knows before the round.
  const std::int64_t first = last_shown + 1;
  std::vector<std::int64_t> local(2 + kSwapWindow, 0);
  local[0] = newest;
  local[1] = done ? 1 : 0;
  for (std::int64_t f : held)
    if (f >= first && f < first + kSwapWindow) local[static_cast<std::size_t>(2 + f - first)] = 1;
  const auto global = b.all_min(local);
  const std::int64_t min_newest = global[0];
  const bool all_done = global[1] == 1;
  // The window of frames every node can name: starts after the last shown frame, but never
  // further back than 64 frames below the newest frame all nodes have reached.
  const std::int64_t base = std::max(first, min_newest - (kSwapWindow - 1));
  std::uint64_t common = 0;
  if (base == first) {
    for (int i = 0; i < kSwapWindow; ++i)
      if (global[static_cast<std::size_t>(2 + i)] == 1) common |= std::uint64_t{1} << i;
  } else {
    // Every node is more than a window ahead of the last shown frame (after an outage, a
    // restarted server): a second collective over the window below the newest common frame.
    std::uint64_t mask = 0;
    for (std::int64_t f : held)
      if (f >= base && f < base + kSwapWindow) mask |= std::uint64_t{1} << (f - base);
    common = b.all_and(mask);
  }
  SwapDecision d;
  if (common != 0) {
    const int newest_bit = 63 - std::countl_zero(common);
    const int floor_bit = std::max(0, newest_bit - std::max(0, max_lag));
    const std::uint64_t in_reach = common & ~((std::uint64_t{1} << floor_bit) - 1);
    d.frame = base + std::countr_zero(in_reach);
  }
  d.stop = all_done && common == 0;
  return d;
}

class LocalMember final : public SwapBarrier {
 public:
  LocalMember(LocalSwapGroup& g, int r) : group_(g), rank_(r) {}
  int rank() const override { return rank_; }
  int size() const override { return group_.size_; }
  std::vector<std::int64_t> all_min(std::span<const std::int64_t> v) override {
    return group_.reduce({v.begin(), v.end()}, false);
  }
  std::uint64_t all_and(std::uint64_t mask) override {
    return static_cast<std::uint64_t>(group_.reduce({static_cast<std::int64_t>(mask)}, true)[0]);
  }
  void barrier() override { group_.reduce({}, false); }
  std::vector<std::vector<std::uint8_t>> gather(std::span<const std::uint8_t> mine) override {
    return group_.gather(rank_, mine);
  }

 private:
  LocalSwapGroup& group_;
  int rank_;
};

LocalSwapGroup::LocalSwapGroup(int size) : size_(size) {
  if (size <= 0) throw std::invalid_argument("LocalSwapGroup: size must be positive");
  for (int r = 0; r < size; ++r) members_.push_back(std::make_unique<LocalMember>(*this, r));
}
LocalSwapGroup::~LocalSwapGroup() = default;

SwapBarrier& LocalSwapGroup::member(int r) { return *members_.at(static_cast<std::size_t>(r)); }

std::vector<std::int64_t> LocalSwapGroup::reduce(std::vector<std::int64_t> values, bool is_and) {
  std::unique_lock lock(mutex_);
  const std::uint64_t gen = generation_;
  if (arrived_ == 0) {
    acc_ = std::move(values);
  } else {
    if (acc_.size() != values.size()) throw std::logic_error("LocalSwapGroup: ranks disagree on the operation");
    for (std::size_t i = 0; i < acc_.size(); ++i)
      acc_[i] = is_and ? (acc_[i] & values[i]) : std::min(acc_[i], values[i]);
  }
  if (++arrived_ == size_) {
    result_ = acc_;
    arrived_ = 0;
    ++generation_;
    cv_.notify_all();
  } else {
    cv_.wait(lock, [&] { return generation_ != gen; });
  }
  return result_;
}

std::vector<std::vector<std::uint8_t>> LocalSwapGroup::gather(int rank, std::span<const std::uint8_t> mine) {
  std::unique_lock lock(mutex_);
  const std::uint64_t gen = generation_;
  if (arrived_ == 0) gathered_.assign(static_cast<std::size_t>(size_), {});
  gathered_[static_cast<std::size_t>(rank)].assign(mine.begin(), mine.end());
  if (++arrived_ == size_) {
    gather_result_ = std::move(gathered_);
    arrived_ = 0;
    ++generation_;
    cv_.notify_all();
  } else {
    cv_.wait(lock, [&] { return generation_ != gen; });
  }
  if (rank != 0) return {};
  return gather_result_;
}

}  // namespace gazecast::client
