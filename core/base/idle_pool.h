#pragma once
/// Work arrays kept between calls of an immutable object's const methods.

#include <cstddef>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

namespace deform {

/// Idle objects of type T, kept for the next call: a call leases one (or
/// makes one when concurrent calls hold them all) and gives it back when
/// the lease ends, so that repeated calls allocate nothing. Memory
/// allocated afresh per call (megabytes a solve on large meshes) is faulted
/// in again whenever the allocator has handed it back to the system.
/// Thread-safe; at most `keep` idle objects are kept (the others are freed).
template <class T>
class IdlePool {
 public:
  explicit IdlePool(std::size_t keep) : keep_(keep) {}
  IdlePool(const IdlePool&) = delete;
  IdlePool& operator=(const IdlePool&) = delete;

  /// One object, given back to its pool when the lease ends.
  class Lease {
   public:
    Lease(IdlePool* pool, std::unique_ptr<T> object) : pool_(pool), object_(std::move(object)) {}
    Lease(Lease&& other) noexcept : pool_(std::exchange(other.pool_, nullptr)),
                                    object_(std::move(other.object_)) {}
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    Lease& operator=(Lease&&) = delete;
    ~Lease() {
      if (pool_ && object_) pool_->giveBack(std::move(object_));
    }
    T* operator->() const { return object_.get(); }
    T& operator*() const { return *object_; }

   private:
    IdlePool* pool_;
    std::unique_ptr<T> object_;
  };

  /// An idle object for which fits(object) holds, or make()'s new one.
  template <class Fits, class Make>
  Lease lease(const Fits& fits, const Make& make) {
    {
      std::lock_guard lock(mutex_);
      for (auto it = idle_.begin(); it != idle_.end(); ++it)
        if (fits(**it)) {
          std::unique_ptr<T> object = std::move(*it);
          idle_.erase(it);
          return Lease(this, std::move(object));
        }
    }
    return Lease(this, make());
  }

  /// Keeps `object` for a later lease, unless `keep` are idle already.
  void giveBack(std::unique_ptr<T> object) {
    std::lock_guard lock(mutex_);
    if (idle_.size() < keep_) idle_.push_back(std::move(object));
  }

 private:
  const std::size_t keep_;
  std::mutex mutex_;
  std::vector<std::unique_ptr<T>> idle_;
};

}  // namespace deform
