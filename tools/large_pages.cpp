// The command line's allocation policy: large blocks in transparent huge pages.
//
// A 10-minute recording moves some hundred MB through series, prefix integrals and per-window
// Jacobians. On this kind of machine (a VM) the first touch of each 4 KiB page costs a trap; with
// glibc's default policy every large vector is a fresh mmap, so that faulting took about half of
// the whole run. Blocks of kLargeBlock bytes or more are therefore mapped here directly and
// marked for huge pages (madvise; the kernel's THP setting "madvise" honours it, "never" ignores
// it and nothing else changes). Freed large blocks are kept for reuse (see Cache), since
// each fit allocates its buffers anew and a fresh huge page is zeroed by the kernel on first
// touch. Small blocks go to malloc, told to serve everything below 2 MiB from its heap and to
// keep freed memory for reuse rather than return it (and fault it in again). This replaces the global
// operator new/delete of the executable only (a standard replacement, [new.delete]); the library
// and its other users keep their own allocator. Sanitizer builds keep the sanitizer's.
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__) && defined(__linux__)

#include <malloc.h>
#include <sys/mman.h>

#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <new>

namespace {

constexpr std::size_t kLargeBlock = std::size_t{1} << 21;  // 2 MiB, one huge page
constexpr std::size_t kHeader = 16;                        // keeps the alignment of max_align_t
constexpr std::uint64_t kMapped = 0x4d41505045444d45;      // marks a block mapped here

constexpr std::size_t kCacheEntries = 256;

// Freed large mappings, for reuse by a request that fits (at most twice its size). They are kept
// while the large blocks in use and kept together stay within the most ever in use at once: the
// cache never raises the peak memory, and a run that frees and allocates a series again and again
// (an hour's fits) gets its pages back instead of fresh ones (each zeroed by the kernel, about
// 1 ms per MB on this kind of VM: with a fixed 128 MB cache the rich hour mapped 1.9 GB afresh).
struct Cache {
  std::mutex mutex;
  void* base[kCacheEntries] = {};
  std::size_t size[kCacheEntries] = {};
  std::size_t bytes = 0;      // kept here
  std::size_t in_use = 0;     // mapped large blocks handed out
  std::size_t peak_use = 0;   // the most of them ever in use at once

  // Before a fresh mapping of s bytes: kept blocks are given back to the system until the
  // mapped total stays within the peak in use (or within what is in use with the new block).
  void make_room(std::size_t s) {
    std::lock_guard<std::mutex> lock(mutex);
    const std::size_t limit = std::max(peak_use, in_use + s);
    for (std::size_t i = 0; i < kCacheEntries && in_use + bytes + s > limit; ++i) {
      if (base[i] == nullptr) continue;
      ::munmap(base[i], size[i]);
      bytes -= size[i];
      base[i] = nullptr;
    }
  }
  void mapped(std::size_t s) {
    std::lock_guard<std::mutex> lock(mutex);
    in_use += s;
    peak_use = std::max(peak_use, in_use);
  }
  void* take(std::size_t want) {
    std::lock_guard<std::mutex> lock(mutex);
    std::size_t best = kCacheEntries;
    for (std::size_t i = 0; i < kCacheEntries; ++i) {
      if (base[i] != nullptr && size[i] >= want && size[i] <= 2 * want && (best == kCacheEntries || size[i] < size[best])) best = i;
    }
    if (best == kCacheEntries) return nullptr;
    void* b = base[best];
    base[best] = nullptr;
    bytes -= size[best];
    in_use += size[best];
    return b;
  }
  bool keep(void* b, std::size_t s) {
    std::lock_guard<std::mutex> lock(mutex);
    in_use -= s;
    if (in_use + bytes + s > peak_use) return false;
    for (std::size_t i = 0; i < kCacheEntries; ++i) {
      if (base[i] == nullptr) {
        base[i] = b;
        size[i] = s;
        bytes += s;
        return true;
      }
    }
    return false;
  }
};
Cache& cache() {
  static Cache* c = new (std::malloc(sizeof(Cache))) Cache();  // never destroyed: frees may come after exit
  return *c;
}

// Every block starts with a header: [mapping size or 0][tag]; the caller's pointer follows it.
void* allocate(std::size_t n) {
  if (n >= kLargeBlock - kHeader) {
    const std::size_t want = (n + kHeader + kLargeBlock - 1) & ~(kLargeBlock - 1);
    if (void* reused = cache().take(want)) return static_cast<char*>(reused) + kHeader;
    const std::size_t size = want;
    cache().make_room(size);
    void* base = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (base == MAP_FAILED) return nullptr;
    ::madvise(base, size, MADV_HUGEPAGE);
    cache().mapped(size);
    auto* header = static_cast<std::uint64_t*>(base);
    header[0] = size;
    header[1] = kMapped;
    return static_cast<char*>(base) + kHeader;
  }
  void* base = std::malloc(n + kHeader);
  if (base == nullptr) return nullptr;
  auto* header = static_cast<std::uint64_t*>(base);
  header[0] = 0;
  header[1] = 0;
  return static_cast<char*>(base) + kHeader;
}

void release(void* p) noexcept {
  if (p == nullptr) return;
  void* base = static_cast<char*>(p) - kHeader;
  const auto* header = static_cast<const std::uint64_t*>(base);
  if (header[1] == kMapped) {
    if (!cache().keep(base, header[0])) ::munmap(base, header[0]);
  } else {
    std::free(base);
  }
}

void* allocate_or_throw(std::size_t n) {
  while (true) {
    if (void* p = allocate(n == 0 ? 1 : n)) return p;
    std::new_handler handler = std::get_new_handler();
    if (handler == nullptr) throw std::bad_alloc();
    handler();
  }
}

// Before main: malloc's policy for the blocks below kLargeBlock.
const bool kMallocConfigured = [] {
  mallopt(M_MMAP_THRESHOLD, static_cast<int>(kLargeBlock));
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  return true;
}();

}  // namespace

void* operator new(std::size_t n) { return allocate_or_throw(n); }
void* operator new[](std::size_t n) { return allocate_or_throw(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return allocate(n == 0 ? 1 : n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return allocate(n == 0 ? 1 : n); }
void operator delete(void* p) noexcept { release(p); }
void operator delete[](void* p) noexcept { release(p); }
void operator delete(void* p, std::size_t) noexcept { release(p); }
void operator delete[](void* p, std::size_t) noexcept { release(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { release(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { release(p); }

#endif
