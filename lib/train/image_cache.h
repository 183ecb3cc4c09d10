// The decoded-image cache behind gss::Dataset::image_shared: an LRU keyed by view index under a byte cap.
// shared_ptr so an evicted image stays alive for a caller still using it; only the bytes the cache itself
// holds count against the cap. Thread-safe.
#pragma once
#include <cstddef>
#include <list>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <utility>

#include "gsscale/image.h"

namespace gss {

class ImageCache {
 public:
  explicit ImageCache(size_t cap_bytes) : cap_(cap_bytes) {}

  // The cached image of `key` (now the most recently used), or null.
  std::shared_ptr<const Image> find(size_t key);

  // Caches `image` under `key`, evicting the least recently used until it fits, and returns it; returns
  // the image already there when another thread won the race, and caches nothing larger than the cap.
  std::shared_ptr<const Image> insert(size_t key, std::shared_ptr<const Image> image);

  size_t bytes() const;

 private:
  mutable std::mutex mutex_;
  size_t cap_;
  std::list<size_t> order_;  // most recently used first
  std::unordered_map<size_t, std::pair<std::shared_ptr<const Image>, std::list<size_t>::iterator>> entries_;
  size_t bytes_ = 0;
};

}  // namespace gss
