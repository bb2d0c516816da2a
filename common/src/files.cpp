#include "gazecast/common/files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

namespace gazecast {
namespace fs = std::filesystem;

namespace {
std::string errno_text() { return std::strerror(errno); }

fs::path temporary_beside(const fs::path& target) {
  static std::atomic<unsigned> counter{0};
  return target.parent_path() /
         ("." + target.filename().string() + ".tmp." + std::to_string(::getpid()) + "." +
          std::to_string(counter++));
}
}  // namespace

Result<std::vector<std::uint8_t>> read_file(const fs::path& path) {
  // A directory opens as a stream on Linux and then throws from the first read (libstdc++).
  std::error_code ec;
  if (fs::is_directory(path, ec)) return Error{path.string() + ": is a directory, not a file"};
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{path.string() + ": cannot open (" + errno_text() + ")"};
  try {
    std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) return Error{path.string() + ": read error"};
    return bytes;
  } catch (const std::ios_base::failure& e) {
    return Error{path.string() + ": read error (" + e.what() + ")"};
  }
}

Result<std::string> read_text_file(const fs::path& path) {
  // A directory opens as a stream on Linux and then throws from the first read (libstdc++).
  std::error_code ec;
  if (fs::is_directory(path, ec)) return Error{path.string() + ": is a directory, not a file"};
  std::ifstream in(path, std::ios::binary);
  if (!in) return Error{path.string() + ": cannot open (" + errno_text() + ")"};
  try {
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) return Error{path.string() + ": read error"};
    return text;
  } catch (const std::ios_base::failure& e) {
    return Error{path.string() + ": read error (" + e.what() + ")"};
  }
}

AtomicFileWriter::AtomicFileWriter(fs::path target, fs::path tmp, int fd)
    : target_(std::move(target)), tmp_(std::move(tmp)), fd_(fd) {}

AtomicFileWriter::AtomicFileWriter(AtomicFileWriter&& other) noexcept
    : target_(std::move(other.target_)), tmp_(std::move(other.tmp_)), fd_(other.fd_) {
  other.fd_ = -1;
}

AtomicFileWriter::~AtomicFileWriter() {
  if (fd_ >= 0) {
    ::close(fd_);
    std::error_code ec;
    fs::remove(tmp_, ec);
  }
}

Result<AtomicFileWriter> AtomicFileWriter::open(const fs::path& path) {
  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  if (ec) return Error{path.parent_path().string() + ": cannot create folder (" + ec.message() + ")"};
  fs::path tmp = temporary_beside(path);
  int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Error{tmp.string() + ": cannot create (" + errno_text() + ")"};
  return AtomicFileWriter(path, tmp, fd);
}

Status AtomicFileWriter::write(std::span<const std::uint8_t> bytes) {
  if (fd_ < 0) return Error{target_.string() + ": writer already closed"};
  std::size_t done = 0;
  while (done < bytes.size()) {
    ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return Error{target_.string() + ": write failed (" + errno_text() + ")"};
    }
    done += static_cast<std::size_t>(n);
  }
  return ok_status();
}

Status AtomicFileWriter::commit() {
  if (fd_ < 0) return Error{target_.string() + ": writer already closed"};
  bool synced = ::fsync(fd_) == 0;
  bool closed = ::close(fd_) == 0;
  fd_ = -1;
  if (!synced || !closed) {
    std::error_code ec;
    fs::remove(tmp_, ec);
    return Error{target_.string() + ": flushing failed (" + errno_text() + ")"};
  }
  if (::rename(tmp_.c_str(), target_.c_str()) != 0) {
    std::string why = errno_text();
    std::error_code ec;
    fs::remove(tmp_, ec);
    return Error{target_.string() + ": cannot move into place (" + why + ")"};
  }
  return ok_status();
}

Status write_file_atomic(const fs::path& path, std::span<const std::uint8_t> bytes) {
  auto writer = AtomicFileWriter::open(path);
  if (!writer) return writer.error();
  if (auto s = writer->write(bytes); !s) return s;
  return writer->commit();
}

Status write_text_atomic(const fs::path& path, const std::string& text) {
  return write_file_atomic(path, {reinterpret_cast<const std::uint8_t*>(text.data()), text.size()});
}

Status write_json_atomic(const fs::path& path, const nlohmann::json& json) {
  return write_text_atomic(path, json.dump(2) + "\n");
}

}  // namespace gazecast
