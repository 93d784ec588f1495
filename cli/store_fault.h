#pragma once
// How the commands that read or write stores report a store's fault (docs/MONTECARLO.md,
// "Exit status").

#include <iostream>
#include <string_view>

#include "wingman/mc/store.h"

namespace wingman::cli {

/// Says `e` on the standard error after `command` ("wingman estimate: ...") and returns the
/// exit status: kExitStoreFault for a write the machine refused (a StoreWriteError), 2 for a
/// store that cannot be read or is not one.
inline int ReportStoreFault(std::string_view command, const mc::StoreError& e) {
  std::cerr << command << ": " << e.what() << "\n";
  return dynamic_cast<const mc::StoreWriteError*>(&e) != nullptr ? mc::kExitStoreFault : 2;
}

}  // namespace wingman::cli
