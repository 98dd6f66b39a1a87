#pragma once
/// layerscope's one exception hierarchy. Validate at the public boundary, throw one of these with a
/// message that says what was expected and what was found (with names and units); only
/// exit_code() maps them to the exit codes (docs/formats.md, "Exit codes").
#include <stdexcept>
#include <string>

namespace layerscope {

struct Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};
/// Bad file, shape or pixel-size mismatch, non-finite data.
struct InputError : Error {
  using Error::Error;
};
/// Bad or unknown key, out-of-range value.
struct ConfigError : Error {
  using Error::Error;
};
/// The analysis cannot be done on valid input (e.g. no valid pixels).
struct AnalysisError : Error {
  using Error::Error;
};
/// An output exists and --force was not given, or it cannot be written.
struct OutputError : Error {
  using Error::Error;
};

/// A long run stopped on request (signal, step or wall-time limit) after writing a checkpoint;
/// `--resume` continues it.
struct Interrupted : Error {
  using Error::Error;
};

/// The exit code of an error: InputError 3, ConfigError 4, AnalysisError 5, OutputError 6,
/// Interrupted 7, anything else 1 (a command-line parse error, 2, is the CLI's own).
inline int exit_code(const std::exception& e) {
  if (dynamic_cast<const InputError*>(&e)) return 3;
  if (dynamic_cast<const ConfigError*>(&e)) return 4;
  if (dynamic_cast<const AnalysisError*>(&e)) return 5;
  if (dynamic_cast<const OutputError*>(&e)) return 6;
  if (dynamic_cast<const Interrupted*>(&e)) return 7;
  return 1;
}

}  // namespace layerscope
