// The decoded-image LRU (train/image_cache.h).
#include "train/image_cache.h"

namespace gss {

std::shared_ptr<const Image> ImageCache::find(size_t key) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = entries_.find(key);
  if (it == entries_.end()) return nullptr;
  order_.splice(order_.begin(), order_, it->second.second);
  return it->second.first;
}

std::shared_ptr<const Image> ImageCache::insert(size_t key, std::shared_ptr<const Image> image) {
  const size_t bytes = image->pixels.size() * sizeof(float);
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = entries_.find(key);
  if (it != entries_.end()) return it->second.first;  // another thread won the race
  if (bytes > cap_) return image;                     // larger than the whole cap: do not cache
  while (bytes_ + bytes > cap_ && !order_.empty()) {
    const size_t victim = order_.back();
    auto vit = entries_.find(victim);
    bytes_ -= vit->second.first->pixels.size() * sizeof(float);
    entries_.erase(vit);
    order_.pop_back();
  }
  order_.push_front(key);
  entries_.emplace(key, std::make_pair(image, order_.begin()));
  bytes_ += bytes;
  return image;
}

size_t ImageCache::bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return bytes_;
}

}  // namespace gss
