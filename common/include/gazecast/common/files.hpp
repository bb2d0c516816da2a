#pragma once
// File I/O that never leaves half a file where a good one should be: every writer goes to a
// temporary file beside the target and renames it into place only when all bytes are down.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "gazecast/common/result.hpp"

namespace gazecast {

Result<std::vector<std::uint8_t>> read_file(const std::filesystem::path& path);
Result<std::string> read_text_file(const std::filesystem::path& path);

// Writes bytes to `path` atomically (tmp file + fsync + rename). Creates parent folders.
Status write_file_atomic(const std::filesystem::path& path, std::span<const std::uint8_t> bytes);
Status write_text_atomic(const std::filesystem::path& path, const std::string& text);
Status write_json_atomic(const std::filesystem::path& path, const nlohmann::json& json);

// Streams a file piece by piece and renames it into place on commit(); the temporary file is
// removed if the writer is destroyed without commit (an error path, an exception).
class AtomicFileWriter {
 public:
  static Result<AtomicFileWriter> open(const std::filesystem::path& path);
  AtomicFileWriter(AtomicFileWriter&& other) noexcept;
  AtomicFileWriter& operator=(AtomicFileWriter&&) = delete;
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  ~AtomicFileWriter();

  Status write(std::span<const std::uint8_t> bytes);
  Status commit();

 private:
  AtomicFileWriter(std::filesystem::path target, std::filesystem::path tmp, int fd);
  std::filesystem::path target_;
  std::filesystem::path tmp_;
  int fd_ = -1;
};

}  // namespace gazecast
