#pragma once
// The wingman front program and its helpers (docs/ARCHITECTURE.md, "Programs"). `wingman`
// runs the commands that need the core library only (sim, airframe, field, validate) and
// replaces itself with the helper that runs the others, so that a small command does not map
// the libraries of MPI, the tuner, the live server or the store:
//   wingman-mc    mc, stats, export, replay, merge, verify   (SQLite, OpenMP)
//   wingman-mpi   the same, and mc --mpi                    (+ OpenMPI)
//   wingman-tune  tune                                      (+ NLopt, Ceres)
//   wingman-live  live                                      (+ cpp-httplib)
//   wingman-analysis estimate                               (SQLite, OpenMP, Boost.Math)

namespace wingman::cli {

/// execv of the helper program `name` with this process's own argv (the same command line,
/// parsed again there). It is looked for beside this program (the build tree) and in the
/// installed libexec directory relative to it. Returns only when it cannot be started: then
/// it has said which program it looked for where, and the caller exits 2.
int ExecHelper(const char* name, char** argv);

}  // namespace wingman::cli
