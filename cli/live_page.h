#pragma once
// The live page (cli/live/index.html), embedded at build time.

#include <string_view>

namespace wingman::cli {
/// The whole page: HTML, CSS and JavaScript in one file, nothing fetched from elsewhere.
extern const std::string_view kLivePage;
}  // namespace wingman::cli
