#include "server/store/file_medium_io.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <random>

namespace deform::server {
namespace {

FileIdentity identityOfStat(const struct stat& st) {
  return {static_cast<std::uint64_t>(st.st_dev), static_cast<std::uint64_t>(st.st_ino),
          static_cast<std::uint64_t>(st.st_size),
          static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec};
}

}  // namespace

bool usableId(const std::string& id) {
  return !id.empty() && id.size() <= 200 && id.front() != '.' &&
         id.find_first_of(std::string("/\\\0", 3)) == std::string::npos;
}

std::string fileNameOf(const std::string& key) {
  std::string name;
  for (const unsigned char c : key) {
    if (std::isalnum(c) || c == '-' || c == '_') {
      name += static_cast<char>(c);
    } else {
      char escaped[4];
      std::snprintf(escaped, sizeof escaped, "%%%02X", c);
      name += escaped;
    }
  }
  return name.empty() ? "%" : name;
}

StorageError storageError(const std::string& what, const std::filesystem::path& path, int error) {
  return StorageError(what + " " + path.string() + ": " + std::strerror(error), error);
}

std::optional<FileIdentity> identityOf(const std::filesystem::path& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) return identityOfStat(st);
  if (errno == ENOENT || errno == ENOTDIR) return std::nullopt;
  throw storageError("cannot stat", path, errno);
}

std::optional<std::string> readIfExists(const std::filesystem::path& path, FileIdentity* identity) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT || errno == ENOTDIR) return std::nullopt;
    throw storageError("cannot open", path, errno);
  }
  struct stat st {};
  int error = ::fstat(fd, &st) == 0 ? 0 : errno;
  std::string content;
  if (error == 0) content.resize(static_cast<std::size_t>(st.st_size));
  std::size_t done = 0;
  char more[4096];  // past the size stat gave: a file that grew meanwhile
  while (error == 0) {
    const bool full = done == content.size();
    const ssize_t got = full ? ::read(fd, more, sizeof more)
                             : ::read(fd, content.data() + done, content.size() - done);
    if (got < 0 && errno != EINTR) error = errno;
    if (got == 0) break;
    if (got > 0 && full) content.append(more, static_cast<std::size_t>(got));
    if (got > 0) done += static_cast<std::size_t>(got);
  }
  content.resize(done);
  ::close(fd);
  if (error != 0) throw storageError("cannot read", path, error);
  if (identity) *identity = identityOfStat(st);
  return content;
}

void syncDirectory(const std::filesystem::path& directory) {
  const int fd = ::open(directory.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

std::string randomSuffix() {
  thread_local std::mt19937_64 random{std::random_device{}()};
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(random()));
  return text;
}

FileLock::FileLock(const std::filesystem::path& path, bool create) {
  fd_ = ::open(path.c_str(), O_RDWR | O_CLOEXEC | (create ? O_CREAT : 0), 0644);
  if (fd_ < 0) {
    if (!create && (errno == ENOENT || errno == ENOTDIR)) return;
    throw storageError("cannot open", path, errno);
  }
  struct flock lock {};
  lock.l_type = F_WRLCK;
  lock.l_whence = SEEK_SET;
  while (::fcntl(fd_, F_OFD_SETLKW, &lock) != 0) {
    if (errno == EINTR) continue;
    const int error = errno;
    ::close(fd_);
    fd_ = -1;
    throw storageError("cannot lock", path, error);
  }
}

FileLock::~FileLock() {
  if (fd_ >= 0) ::close(fd_);  // releases the lock
}

bool FileLock::stillAt(const std::filesystem::path& path) const {
  struct stat locked {
  }, named{};
  if (fd_ < 0 || ::fstat(fd_, &locked) != 0 || ::stat(path.c_str(), &named) != 0) return false;
  return locked.st_dev == named.st_dev && locked.st_ino == named.st_ino;
}

}  // namespace deform::server
