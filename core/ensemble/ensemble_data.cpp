#include "core/ensemble/ensemble_data.hpp"

#include <cstdint>
#include <cstring>
#include <functional>
#include <numeric>
#include <stdexcept>

#include "core/io/h5md_reader.hpp"
#include "core/io/h5md_writer.hpp"

namespace shaker::ensemble {

namespace {

std::size_t product(std::span<const std::size_t> s) {
  return std::accumulate(s.begin(), s.end(), std::size_t{1}, std::multiplies<>());
}

std::string shape_text(const std::vector<std::size_t>& s) {
  std::string t = "[";
  for (std::size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
  return t + "]";
}

}  // namespace

std::size_t EnsembleArray::row_size() const {
  if (combine == Combine::sum) return product(shape);
  return shape.empty() ? 1 : product(std::span(shape).subspan(1));
}

void EnsembleData::add_sum(const std::string& path, std::span<const double> values,
                           std::vector<std::size_t> shape, const std::string& unit) {
  if (product(shape) != values.size())
    throw std::invalid_argument("ensemble array '" + path + "': " + std::to_string(values.size()) +
                                " values for shape " + shape_text(shape));
  auto [it, fresh] = arrays_.try_emplace(path);
  EnsembleArray& a = it->second;
  if (fresh) {
    a.combine = Combine::sum;
    a.shape = std::move(shape);
    a.data.assign(values.size(), 0.0);
    a.unit = unit;
  } else if (a.combine != Combine::sum || a.shape != shape) {
    throw std::invalid_argument("ensemble array '" + path + "': shape " + shape_text(shape) +
                                " does not match " + shape_text(a.shape));
  }
  for (std::size_t i = 0; i < values.size(); ++i) a.data[i] += values[i];
}

void EnsembleData::append_row(const std::string& path, std::span<const double> row,
                              std::vector<std::size_t> row_shape, const std::string& unit) {
  if (product(row_shape) != row.size())
    throw std::invalid_argument("ensemble array '" + path + "': " + std::to_string(row.size()) +
                                " values for row shape " + shape_text(row_shape));
  auto [it, fresh] = arrays_.try_emplace(path);
  EnsembleArray& a = it->second;
  if (fresh) {
    a.combine = Combine::concatenate;
    a.shape = {0};
    a.shape.insert(a.shape.end(), row_shape.begin(), row_shape.end());
    a.unit = unit;
  } else if (a.combine != Combine::concatenate ||
             std::vector<std::size_t>(a.shape.begin() + 1, a.shape.end()) != row_shape) {
    throw std::invalid_argument("ensemble array '" + path + "': row shape " +
                                shape_text(row_shape) + " does not match " + shape_text(a.shape));
  }
  a.data.insert(a.data.end(), row.begin(), row.end());
  ++a.shape[0];
}

void EnsembleData::combine(const EnsembleData& other) {
  for (const auto& [path, b] : other.arrays_) {
    auto it = arrays_.find(path);
    if (it == arrays_.end()) {
      if (!arrays_.empty())
        throw std::invalid_argument("ensemble array '" + path + "' exists in only one of the runs");
      continue;
    }
    const EnsembleArray& a = it->second;
    const bool same_rows =
        a.shape.size() == b.shape.size() &&
        (a.combine == Combine::sum
             ? a.shape == b.shape
             : std::equal(a.shape.begin() + 1, a.shape.end(), b.shape.begin() + 1));
    if (a.combine != b.combine || !same_rows)
      throw std::invalid_argument("ensemble array '" + path + "' has shape " + shape_text(a.shape) +
                                  " in one run and " + shape_text(b.shape) + " in the other");
  }
  for (const auto& [path, a] : arrays_)
    if (!other.arrays_.count(path) && !other.arrays_.empty())
      throw std::invalid_argument("ensemble array '" + path + "' exists in only one of the runs");
  if (arrays_.empty()) {
    arrays_ = other.arrays_;
    return;
  }
  for (const auto& [path, b] : other.arrays_) {
    EnsembleArray& a = arrays_.at(path);
    if (a.combine == Combine::sum) {
      for (std::size_t i = 0; i < b.data.size(); ++i) a.data[i] += b.data[i];
    } else {
      a.data.insert(a.data.end(), b.data.begin(), b.data.end());
      a.shape[0] += b.shape[0];
    }
  }
}

namespace {

constexpr char pack_magic[4] = {'S', 'H', 'E', '1'};

template <class T>
void put(std::vector<char>& out, const T& v) {
  const std::size_t at = out.size();
  out.resize(at + sizeof(T));
  std::memcpy(out.data() + at, &v, sizeof(T));
}

void put_string(std::vector<char>& out, const std::string& s) {
  put<std::uint64_t>(out, s.size());
  out.insert(out.end(), s.begin(), s.end());
}

struct Reader {
  std::span<const char> bytes;
  std::size_t at = 0;
  void need(std::size_t n) const {
    if (n > bytes.size() - at)
      throw std::invalid_argument("packed ensemble record: truncated at byte " + std::to_string(at));
  }
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, bytes.data() + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  std::string get_string() {
    const auto n = get<std::uint64_t>();
    need(n);
    std::string s(bytes.data() + at, n);
    at += n;
    return s;
  }
};

}  // namespace

std::vector<char> EnsembleData::pack() const {
  std::vector<char> out(4);
  std::memcpy(out.data(), pack_magic, 4);
  put<std::uint64_t>(out, arrays_.size());
  for (const auto& [path, a] : arrays_) {
    put_string(out, path);
    put<std::uint8_t>(out, a.combine == Combine::sum ? 0 : 1);
    put_string(out, a.unit);
    put<std::uint64_t>(out, a.shape.size());
    for (std::size_t d : a.shape) put<std::uint64_t>(out, d);
    put<std::uint64_t>(out, a.data.size());
    const std::size_t at = out.size(), bytes = a.data.size() * sizeof(double);
    out.resize(at + bytes);
    if (bytes) std::memcpy(out.data() + at, a.data.data(), bytes);
  }
  return out;
}

EnsembleData EnsembleData::unpack(std::span<const char> bytes) {
  Reader r{bytes};
  r.need(4);
  if (std::memcmp(bytes.data(), pack_magic, 4) != 0)
    throw std::invalid_argument("packed ensemble record: bad magic");
  r.at = 4;
  EnsembleData out;
  const auto n = r.get<std::uint64_t>();
  for (std::uint64_t k = 0; k < n; ++k) {
    const std::string path = r.get_string();
    EnsembleArray a;
    a.combine = r.get<std::uint8_t>() == 0 ? Combine::sum : Combine::concatenate;
    a.unit = r.get_string();
    const auto rank = r.get<std::uint64_t>();
    r.need(rank * sizeof(std::uint64_t));
    for (std::uint64_t d = 0; d < rank; ++d) a.shape.push_back(r.get<std::uint64_t>());
    const auto count = r.get<std::uint64_t>();
    if (count > (bytes.size() - r.at) / sizeof(double))
      throw std::invalid_argument("packed ensemble record: truncated data of '" + path + "'");
    a.data.resize(count);
    std::memcpy(a.data.data(), bytes.data() + r.at, count * sizeof(double));
    r.at += count * sizeof(double);
    out.arrays_.emplace(path, std::move(a));
  }
  if (r.at != bytes.size()) throw std::invalid_argument("packed ensemble record: trailing bytes");
  return out;
}

const EnsembleArray& EnsembleData::at(const std::string& path) const {
  auto it = arrays_.find(path);
  if (it == arrays_.end()) throw std::out_of_range("no ensemble array '" + path + "'");
  return it->second;
}

void EnsembleData::write(io::H5mdWriter& w) const {
  for (const auto& [path, a] : arrays_) {
    const std::string full = "/ensemble/" + path;
    // Columns of different units ("1, sigma, tau0") are no single H5MD unit: they are said in
    // column_units instead.
    const bool per_column = a.unit.find_first_of(",(") != std::string::npos;
    w.write_array(full, a.data, a.shape, per_column ? std::string() : a.unit);
    if (per_column) w.set_attribute(full, "column_units", a.unit);
    w.set_attribute(full, "combine", a.combine == Combine::sum ? "sum" : "concatenate");
  }
}

EnsembleData EnsembleData::read(const io::H5mdReader& r) {
  EnsembleData out;
  if (!r.exists("/ensemble")) return out;
  std::function<void(const std::string&, const std::string&)> walk = [&](const std::string& abs,
                                                                         const std::string& rel) {
    for (const auto& name : r.list(abs)) {
      const std::string child = abs + "/" + name, key = rel.empty() ? name : rel + "/" + name;
      if (r.is_group(child)) {
        walk(child, key);
        continue;
      }
      EnsembleArray a;
      if (r.has_attribute(child, "combine")) {
        const std::string c = r.read_string_attribute(child, "combine");
        if (c == "sum")
          a.combine = Combine::sum;
        else if (c == "concatenate")
          a.combine = Combine::concatenate;
        else
          throw std::runtime_error("'" + child + "' in '" + r.path() + "': unknown combine rule '" +
                                   c + "'");
      }
      a.data = r.read_doubles(child, &a.shape);
      if (r.has_attribute(child, "unit")) {
        a.unit = r.read_string_attribute(child, "unit");
        try {  // files written before the H5MD unit syntax: "sigma / tau0" -> "sigma tau0-1"
          a.unit = io::h5md_unit(a.unit);
        } catch (const std::invalid_argument&) {
        }
      } else if (r.has_attribute(child, "column_units")) {
        a.unit = r.read_string_attribute(child, "column_units");
      }
      out.arrays_[key] = std::move(a);
    }
  };
  walk("/ensemble", "");
  return out;
}

}  // namespace shaker::ensemble
