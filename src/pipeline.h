// Two threads on one sequential job: a producer thread computes items in order, this thread
// consumes them in the same order (docs/math.md, "Two threads, the same bits"). The arithmetic is
// the same as one thread doing both in turn, so the result is the same to the last bit for any
// number of threads; only the wall time changes. Used where a pass over the data has a part that
// needs no state from the item before it (a window's residual and Jacobian) and a part that does
// (sums in order, a whitening recursion), and where an item's work (some 200 ns) is well above
// the cost of handing it over (some 50 ns for a window's 260 bytes on this kind of machine).
// Also run_on_threads, for a few coarse pieces of work that need no order.
#pragma once

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace imualign {

/// The number of threads to use: `requested`, or all cores for 0.
inline unsigned resolve_threads(unsigned requested) {
  if (requested > 0) return requested;
  const unsigned cores = std::thread::hardware_concurrency();
  return cores > 0 ? cores : 1;
}

/// f(i) for every i in [0, n): f(0) on this thread, each other i on a thread of its own, and any
/// whose thread cannot be had (a process limit) on this thread after f(0). An exception from any
/// f(i) (an allocation that fails) is rethrown here once every thread has joined: the lowest i's.
/// For a few coarse pieces of work (a file's chunks, a trial's datasets, the cluster's frames).
template <class F>
void run_on_threads(std::size_t n, F&& f) {
  std::vector<std::exception_ptr> errors(n);
  auto guarded = [&](std::size_t i) {
    try {
      f(i);
    } catch (...) {
      errors[i] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  std::vector<std::size_t> here = {0};
  for (std::size_t i = 1; i < n; ++i) {
    try {
      pool.emplace_back(guarded, i);
    } catch (const std::system_error&) {
      here.push_back(i);
    }
  }
  if (n > 0) {
    for (std::size_t i : here) guarded(i);
  }
  for (auto& t : pool) t.join();
  for (const auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

/// Runs produce(emit) and hands every item it emits, in order, to consume(item). With
/// `parallel`, produce runs on a second thread and the items pass through a ring of blocks;
/// otherwise each item is consumed as it is emitted. An exception from either side stops both
/// and is rethrown here (the producer's first).
template <class Item, class Produce, class Consume>
void run_pipeline(bool parallel, Produce&& produce, Consume&& consume) {
  if (!parallel) {
    produce([&](const Item& item) { consume(item); });
    return;
  }
  constexpr std::size_t kBlock = 256;  // items per block
  constexpr std::uint32_t kSlots = 8;  // blocks in flight
  constexpr std::uint32_t kDone = 1u << 31;
  struct Stop {};  // unwinds the producer when the consumer has failed
  std::array<std::vector<Item>, kSlots> slots;
  std::array<std::size_t, kSlots> filled{};
  for (auto& s : slots) s.resize(kBlock);
  // head: blocks published (kDone set once the producer has finished); tail: blocks consumed.
  std::atomic<std::uint32_t> head{0}, tail{0};
  std::atomic<bool> stop{false};
  std::exception_ptr produce_error;
  auto work = [&] {
    std::uint32_t block = 0;
    std::size_t n = 0;
    auto wait_for_room = [&] {
      std::uint32_t t = tail.load(std::memory_order_acquire);
      while (block - t >= kSlots) {
        if (stop.load(std::memory_order_acquire)) throw Stop{};
        tail.wait(t, std::memory_order_acquire);
        t = tail.load(std::memory_order_acquire);
      }
      if (stop.load(std::memory_order_acquire)) throw Stop{};
    };
    auto publish = [&] {
      filled[block % kSlots] = n;
      ++block;
      n = 0;
      head.store(block, std::memory_order_release);
      head.notify_one();
    };
    try {
      produce([&](const Item& item) {
        if (n == 0) wait_for_room();
        slots[block % kSlots][n] = item;
        if (++n == kBlock) publish();
      });
      if (n > 0) publish();  // its room was taken when it was started
    } catch (const Stop&) {
    } catch (...) {
      produce_error = std::current_exception();
    }
    head.store(block | kDone, std::memory_order_release);
    head.notify_one();
  };
  std::thread worker;
  try {
    worker = std::thread(work);
  } catch (const std::system_error&) {  // no thread to be had (a process limit): one thread, the same result
    produce([&](const Item& item) { consume(item); });
    return;
  }
  std::exception_ptr consume_error;
  try {
    std::uint32_t block = 0;
    while (true) {
      std::uint32_t h = head.load(std::memory_order_acquire);
      while ((h & ~kDone) == block && !(h & kDone)) {
        head.wait(h, std::memory_order_acquire);
        h = head.load(std::memory_order_acquire);
      }
      if ((h & ~kDone) == block) break;  // finished, and every block consumed
      const std::vector<Item>& items = slots[block % kSlots];
      const std::size_t count = filled[block % kSlots];
      for (std::size_t i = 0; i < count; ++i) consume(items[i]);
      ++block;
      tail.store(block, std::memory_order_release);
      tail.notify_one();
    }
  } catch (...) {
    consume_error = std::current_exception();
    stop.store(true, std::memory_order_release);
    tail.store(~0u >> 1, std::memory_order_release);  // wakes a waiting producer
    tail.notify_one();
  }
  worker.join();
  if (produce_error) std::rethrow_exception(produce_error);
  if (consume_error) std::rethrow_exception(consume_error);
}

}  // namespace imualign
