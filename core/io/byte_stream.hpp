#pragma once
/// \file
/// Plain little binary streams for checkpoints (core/run/checkpoint.hpp): values are copied
/// byte for byte, so doubles come back bit-identical (what exact resume needs), and every
/// read is bounds-checked (a truncated or foreign file fails with a message, never reads past
/// the end).

#include <cstdint>
#include <cstring>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

namespace shaker::io {

class ByteSink {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const std::size_t at = bytes_.size();
    bytes_.resize(at + sizeof(T));
    std::memcpy(bytes_.data() + at, &v, sizeof(T));
  }
  template <class T>
  void put_vector(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    put<std::uint64_t>(v.size());
    const std::size_t at = bytes_.size();
    bytes_.resize(at + v.size() * sizeof(T));
    if (!v.empty()) std::memcpy(bytes_.data() + at, v.data(), v.size() * sizeof(T));
  }
  void put_string(const std::string& s) { put_bytes(std::span<const char>(s.data(), s.size())); }
  void put_bytes(std::span<const char> b) {
    put<std::uint64_t>(b.size());
    bytes_.insert(bytes_.end(), b.begin(), b.end());
  }
  std::vector<char>& bytes() { return bytes_; }
  const std::vector<char>& bytes() const { return bytes_; }

 private:
  std::vector<char> bytes_;
};

class ByteSource {
 public:
  explicit ByteSource(std::span<const char> b, std::string what = "checkpoint")
      : b_(b), what_(std::move(what)) {}
  template <class T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T));
    T v;
    std::memcpy(&v, b_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  template <class T>
  std::vector<T> get_vector() {
    const auto n = get<std::uint64_t>();
    if (n > (b_.size() - at_) / sizeof(T)) fail();
    std::vector<T> v(n);
    if (n) std::memcpy(v.data(), b_.data() + at_, n * sizeof(T));
    at_ += n * sizeof(T);
    return v;
  }
  template <class T>
  void get_vector(std::vector<T>& v) { v = get_vector<T>(); }
  std::span<const char> get_bytes() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::span<const char> s = b_.subspan(at_, n);
    at_ += n;
    return s;
  }
  std::string get_string() {
    const std::span<const char> s = get_bytes();
    return {s.data(), s.size()};
  }
  bool done() const { return at_ == b_.size(); }

 private:
  void need(std::uint64_t n) const {
    if (n > b_.size() - at_) fail();
  }
  [[noreturn]] void fail() const { throw std::runtime_error(what_ + ": truncated or corrupt data"); }
  std::span<const char> b_;
  std::size_t at_ = 0;
  std::string what_;
};

}  // namespace shaker::io
