#include "gazecast/client/back_channel_auth.hpp"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <chrono>
#include <cstring>

#include "gazecast/common/files.hpp"

namespace gazecast::client {
namespace {

void put_u16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v >> 8));
  out.push_back(static_cast<std::uint8_t>(v));
}
void put_u64(std::vector<std::uint8_t>& out, std::uint64_t v) {
  for (int s = 56; s >= 0; s -= 8) out.push_back(static_cast<std::uint8_t>(v >> s));
}
std::uint64_t get_u64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// sodium_init() is idempotent and thread-safe; it fails only when the system has no source of
// randomness, and then no key may be made.
void ensure_sodium() {
  if (sodium_init() < 0) {
    std::fprintf(stderr, "gazecast: libsodium could not be initialised (no system randomness)\n");
    std::abort();
  }
}

}  // namespace

static_assert(kSessionKeyBytes == crypto_auth_KEYBYTES);
static_assert(kAuthTagBytes == crypto_auth_BYTES);

Status init_crypto() {
  if (sodium_init() < 0) return Error{"libsodium: sodium_init failed"};
  return ok_status();
}

SessionKey SessionKey::generate() {
  SessionKey k;
  ensure_sodium();  // randombytes needs it
  crypto_auth_keygen(k.bytes.data());
  return k;
}

std::string SessionKey::hex() const {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string s;
  for (std::uint8_t b : bytes) {
    s += kDigits[b >> 4];
    s += kDigits[b & 15];
  }
  return s;
}

Result<SessionKey> SessionKey::load(const std::filesystem::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    return Error{path.string() + ": cannot read the key file: " + std::strerror(errno)};
  // A key others can read is no secret: refuse it, as ssh does with a private key.
  if (st.st_mode & (S_IRWXG | S_IRWXO)) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%03o", static_cast<unsigned>(st.st_mode & 0777));
    return Error{path.string() + ": key file is accessible by group or others (mode " + mode + "); chmod 600 it"};
  }
  auto text = read_text_file(path);
  if (!text) return text.error();
  std::string t = *text;
  while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
  if (t.size() != 2 * kSessionKeyBytes)
    return Error{path.string() + ":1: expected " + std::to_string(2 * kSessionKeyBytes) + " hex digits, found " +
                 std::to_string(t.size()) + " characters"};
  SessionKey k;
  for (std::size_t i = 0; i < kSessionKeyBytes; ++i) {
    const int hi = hex_digit(t[2 * i]), lo = hex_digit(t[2 * i + 1]);
    if (hi < 0 || lo < 0) return Error{path.string() + ":1: character " + std::to_string(2 * i + 1) + " is not a hex digit"};
    k.bytes[i] = static_cast<std::uint8_t>(hi * 16 + lo);
  }
  return k;
}

Status SessionKey::save(const std::filesystem::path& path) const {
  // Created 0600 under a temporary name beside the target, then renamed into place: the key is
  // never readable by others, not even for a moment, and never half written.
  std::error_code ec;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
  const std::filesystem::path tmp = path.string() + ".tmp" + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) return Error{tmp.string() + ": cannot create the key file: " + std::strerror(errno)};
  ::fchmod(fd, 0600);  // the umask may only have narrowed it; make it exactly 0600
  const std::string text = hex() + "\n";
  const bool ok = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok || std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::filesystem::remove(tmp, ec);
    return Error{path.string() + ": cannot write the key file: " + why};
  }
  return ok_status();
}

MessageSealer::MessageSealer(const SessionKey& key, std::uint16_t sender) : key_(key), sender_(sender) { ensure_sodium(); }

std::vector<std::uint8_t> MessageSealer::seal(std::span<const std::uint8_t> message) {
  if (index_ == 0) {
    index_ = static_cast<std::uint64_t>(
        std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
  } else {
    ++index_;
  }
  std::vector<std::uint8_t> out(message.begin(), message.end());
  out.reserve(message.size() + kAuthTrailerBytes);
  put_u16(out, sender_);
  put_u64(out, index_);
  std::array<std::uint8_t, kAuthTagBytes> tag{};
  crypto_auth(tag.data(), out.data(), out.size(), key_.bytes.data());
  out.insert(out.end(), tag.begin(), tag.end());
  return out;
}

bool ReplayWindow::fresh(std::uint64_t index) const {
  if (!any_ || index > highest_) return true;
  const std::uint64_t behind = highest_ - index;
  if (behind >= kReplayWindow) return false;
  return !(seen_ & (std::uint64_t{1} << behind));
}

void ReplayWindow::accept(std::uint64_t index) {
  if (!any_) {
    any_ = true;
    highest_ = index;
    seen_ = 1;
    return;
  }
  if (index > highest_) {
    const std::uint64_t shift = index - highest_;
    seen_ = shift >= kReplayWindow ? 0 : seen_ << shift;
    seen_ |= 1;
    highest_ = index;
    return;
  }
  seen_ |= std::uint64_t{1} << (highest_ - index);
}

const char* to_string(OpenResult r) {
  switch (r) {
    case OpenResult::accepted: return "accepted";
    case OpenResult::forged: return "forged";
    case OpenResult::replayed: return "replayed";
  }
  return "?";
}

OpenedMessage MessageOpener::open(std::span<const std::uint8_t> d) {
  OpenedMessage m;
  // The shortest plain message (header only) is 6 bytes; anything shorter cannot be ours.
  if (d.size() < kAuthTrailerBytes + 6) {
    ++counters_.forged;
    return m;
  }
  const std::size_t signed_len = d.size() - kAuthTagBytes;
  if (crypto_auth_verify(d.data() + signed_len, d.data(), signed_len, key_.bytes.data()) != 0) {
    ++counters_.forged;
    return m;
  }
  const std::uint8_t* trailer = d.data() + d.size() - kAuthTrailerBytes;
  m.sender = static_cast<std::uint16_t>((trailer[0] << 8) | trailer[1]);
  m.index = get_u64(trailer + 2);
  ReplayWindow& w = windows_[m.sender];
  if (!w.fresh(m.index)) {
    ++counters_.replayed;
    m.result = OpenResult::replayed;
    return m;
  }
  w.accept(m.index);
  ++counters_.accepted;
  m.result = OpenResult::accepted;
  m.message = d.first(d.size() - kAuthTrailerBytes);
  return m;
}

}  // namespace gazecast::client

#include <thread>

namespace gazecast::client {
namespace {
std::int64_t steady_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

Result<std::unique_ptr<KeyFileSealer>> KeyFileSealer::open(const std::filesystem::path& path, std::chrono::milliseconds wait) {
  const auto until = std::chrono::steady_clock::now() + wait;
  std::error_code ec;
  while (!std::filesystem::exists(path, ec) && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::unique_ptr<KeyFileSealer> s(new KeyFileSealer(path));
  std::lock_guard lock(s->mutex_);
  if (auto st = s->load_locked(); !st) return st.error();
  return s;
}

Status KeyFileSealer::load_locked() {
  struct stat st {};
  if (::stat(path_.c_str(), &st) != 0) return Error{path_.string() + ": no key file (gazecast-server writes session.key beside the SDP files at start; give the same --key-file to both, or --insecure to both)"};
  auto k = SessionKey::load(path_);
  if (!k) return k.error();
  key_ = *k;
  inode_ = st.st_ino;
  mtime_ns_ = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec;
  sealers_.clear();
  return ok_status();
}

void KeyFileSealer::refresh_locked() {
  const std::int64_t now = steady_us();
  if (now - checked_us_ < 250'000) return;
  checked_us_ = now;
  struct stat st {};
  if (::stat(path_.c_str(), &st) != 0) return;  // being replaced: keep the old key meanwhile
  const std::int64_t mtime = static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec;
  if (st.st_ino == inode_ && mtime == mtime_ns_) return;
  SessionKey old = key_;
  if (load_locked() && key_.bytes != old.bytes) ++reloads_;
}

std::vector<std::uint8_t> KeyFileSealer::seal(std::uint16_t sender, std::span<const std::uint8_t> message) {
  std::lock_guard lock(mutex_);
  refresh_locked();
  auto it = sealers_.find(sender);
  if (it == sealers_.end()) it = sealers_.emplace(sender, MessageSealer(key_, sender)).first;
  return it->second.seal(message);
}

std::uint64_t KeyFileSealer::reloads() const {
  std::lock_guard lock(mutex_);
  return reloads_;
}

}  // namespace gazecast::client
