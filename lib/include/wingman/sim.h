#pragma once
/// The simulator's whole interface: its results (result.h), its trace (trace.h) and the
/// simulator itself (simulate.h).

#include "wingman/result.h"
#include "wingman/simulate.h"
#include "wingman/trace.h"
