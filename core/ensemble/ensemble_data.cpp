#include "core/ensemble/ensemble_data.hpp"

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
