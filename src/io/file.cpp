#include "io/file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "imualign/errors.h"

namespace imualign::io {
namespace {

// Closes the descriptor on every path out.
struct Descriptor {
  int fd;
  ~Descriptor() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

std::string read_file(const std::string& path) {
  Descriptor f{::open(path.c_str(), O_RDONLY | O_CLOEXEC)};
  if (f.fd < 0) throw InputError(path, 0, 0, std::string("cannot open the file (") + std::strerror(errno) + ")");
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) throw InputError(path, 0, 0, std::string("cannot read the file (") + std::strerror(errno) + ")");
  if (S_ISDIR(st.st_mode)) throw InputError(path, 0, 0, "is a directory, not a file");
  // A regular file is read into a buffer of its size and one byte more (so that its end shows
  // without growing the buffer); pipes, devices and growing files in doubling blocks.
  std::string bytes;
  const std::size_t expected = S_ISREG(st.st_mode) && st.st_size > 0 ? static_cast<std::size_t>(st.st_size) : 0;
  bytes.resize(expected > 0 ? expected + 1 : std::size_t{1} << 16);
  std::size_t have = 0;
  while (true) {
    if (have == bytes.size()) bytes.resize(2 * bytes.size());
    const ssize_t n = ::read(f.fd, bytes.data() + have, bytes.size() - have);
    if (n == 0) break;
    if (n < 0) {
      if (errno == EINTR) continue;
      throw InputError(path, 0, 0, std::string("read error (") + std::strerror(errno) + ")");
    }
    have += static_cast<std::size_t>(n);
  }
  bytes.resize(have);
  return bytes;
}


ByteSource ByteSource::open(const std::string& path) {
  Descriptor f{::open(path.c_str(), O_RDONLY | O_CLOEXEC)};
  if (f.fd < 0) throw InputError(path, 0, 0, std::string("cannot open the file (") + std::strerror(errno) + ")");
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) throw InputError(path, 0, 0, std::string("cannot read the file (") + std::strerror(errno) + ")");
  if (S_ISDIR(st.st_mode)) throw InputError(path, 0, 0, "is a directory, not a file");
  if (!S_ISREG(st.st_mode)) return text(path, read_file(path));  // a pipe or a device: no offsets
  const int fd = f.fd;
  f.fd = -1;
  return ByteSource(path, fd, static_cast<std::size_t>(st.st_size), std::string(), false);
}

ByteSource ByteSource::text(const std::string& name, std::string bytes, bool by_offset) {
  const std::size_t size = bytes.size();
  return ByteSource(name, -1, size, std::move(bytes), by_offset);
}

ByteSource::ByteSource(ByteSource&& other) noexcept
    : path_(std::move(other.path_)),
      fd_(other.fd_),
      size_(other.size_),
      bytes_(std::move(other.bytes_)),
      by_offset_(other.by_offset_) {
  other.fd_ = -1;
}

ByteSource::~ByteSource() {
  if (fd_ >= 0) ::close(fd_);
}

void ByteSource::read(std::size_t offset, std::size_t n, char* to) const {
  if (offset > size_ || n > size_ - offset) throw InputError(path_, 0, 0, "read beyond the end of the file");
  if (fd_ < 0) {
    std::memcpy(to, bytes_.data() + offset, n);
    return;
  }
  while (n > 0) {
    const ssize_t got = ::pread(fd_, to, n, static_cast<off_t>(offset));
    if (got < 0) {
      if (errno == EINTR) continue;
      throw InputError(path_, 0, 0, std::string("read error (") + std::strerror(errno) + ")");
    }
    if (got == 0) {
      throw InputError(path_, 0, 0, "the file became shorter while it was read (another program is writing it?)");
    }
    to += got;
    offset += static_cast<std::size_t>(got);
    n -= static_cast<std::size_t>(got);
  }
}

}  // namespace imualign::io
