#pragma once
// A run's child rows as JSON, keyed by the record schema's column names
// (montecarlo/include/wingman/mc/record.h): one format for `wingman export --json` and
// `wingman sim --json`. Header-only, so that the front program writes it without linking the
// Monte-Carlo library.

#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <variant>

#include "json_out.h"
#include "wingman/mc/record.h"

namespace wingman::cli {

/// A value as JSON: an empty nullable text or a negative nullable index as null; a number
/// that is not finite as null (JsonNumber).
inline nlohmann::json JsonField(const std::string& v, bool nullable) {
  return nullable && v.empty() ? nlohmann::json(nullptr) : nlohmann::json(v);
}
inline nlohmann::json JsonField(int v, bool nullable) {
  return nullable && v < 0 ? nlohmann::json(nullptr) : nlohmann::json(v);
}
inline nlohmann::json JsonField(double v, bool) { return JsonNumber(v); }
inline nlohmann::json JsonField(bool v, bool) { return v; }

/// One row as an object of its columns.
template <typename Row>
nlohmann::json RowJson(const Row& row, std::span<const mc::Column<Row>> columns) {
  nlohmann::json o = nlohmann::json::object();
  for (const mc::Column<Row>& c : columns) {
    std::visit([&](auto member) { o[c.name] = JsonField(row.*member, c.nullable); }, c.member);
  }
  return o;
}

}  // namespace wingman::cli
