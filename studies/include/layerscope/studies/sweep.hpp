#pragma once
/// Parameter sweeps of the spreading scenario (`layerscope sweep`).
///
/// A sweep manifest (TOML) names a base spread configuration (`base_config`, a file relative to
/// the manifest, and/or `base_preset`) and its axes: `[axes]` maps a spread key (dotted, quoted:
/// "material.surface_energy_mj_m2") to a list of values, combined as a full grid (the last axis
/// varies fastest); `[[cases]]` lists points given together (each a table of spread keys and an
/// optional `label`), and every case is combined with every grid point. Member k's configuration
/// is the base with its case's and grid point's keys set, resolved and stored in
/// DIR/members/<id>/config.toml; its id is stable: "m007-ti64-g0.64-rpm500-v5".
///
/// Members whose heap-relevant keys agree (SpreadConfig::heap_toml) form a heap group and share
/// one settled heap, DIR/heaps/h<k>.h5: it is settled once, under an exclusive lock
/// (DIR/heaps/h<k>.lock), by whichever job needs it first (or by a settle job that the members
/// wait for), and written atomically, so it is never settled twice nor read half-written.
///
/// `kind = "repose"` makes every member an angle-of-repose test (`dem repose`) of its configuration
/// instead of a spreading run: the heap group's heap is the settled box (a group also shares the
/// surface energy: the box settles with it, as in `dem repose`), the member collapses it
/// and writes DIR/members/<id>/repose.h5; collect writes results/repose.csv, and
/// `dem calibrate-repose --sweep DIR` fits the surface energy over the members.
///
/// A member's state is its DIR/members/<id>/status.json: running (pid, host), done (wall time,
/// steps, particle-steps/s), interrupted (resumable from its checkpoint, bit for bit) or failed
/// (exit code and message); no file: not started.
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "layerscope/dem/spread.hpp"
#include "layerscope/studies/demo.hpp"

namespace layerscope::studies {

namespace fs = std::filesystem;

/// A value of a swept key: a number or a string (TOML integer, float or string).
struct AxisValue {
  std::optional<double> number;
  std::string text;      ///< the string, or the number as written back (shortest form)
  bool integer = false;  ///< a TOML integer
  bool operator==(const AxisValue& o) const {
    return number == o.number && text == o.text && integer == o.integer;
  }
};

/// What a member runs: a spreading run (layer.h5) or an angle-of-repose test (repose.h5).
enum class MemberKind { spread, repose };

struct SweepMember {
  std::size_t index = 0;
  MemberKind kind = MemberKind::spread;
  std::string id;
  std::vector<std::pair<std::string, AxisValue>> keys;  ///< case keys, then grid keys
  std::string case_label;                               ///< empty without [[cases]]
  std::size_t heap_group = 0;
  dem::SpreadConfig config;  ///< resolved
};

struct SweepPlan {
  MemberKind kind = MemberKind::spread;  ///< the manifest's `kind`
  fs::path manifest;
  std::string manifest_text;
  std::vector<std::string> axes;  ///< grid keys, in order
  std::map<std::string, std::vector<AxisValue>> axis_values;
  std::vector<std::string> case_keys;  ///< keys set by [[cases]], in first-seen order
  std::string parameter;  ///< the key the collected study sweeps over (numeric grid axis)
  std::vector<SweepMember> members;
  std::vector<std::vector<std::size_t>> heap_groups;  ///< member indices per group
};

/// Reads a sweep manifest and expands its members. ConfigError naming the file, key and line for
/// unknown keys, an empty axis, an axis the spread configuration does not accept, a key given by
/// both a case and an axis, or duplicate member ids.
SweepPlan load_sweep_manifest(const fs::path& manifest);

/// Cost of one member, estimated before it runs.
struct MemberEstimate {
  double particle_steps = 0;  ///< spreading and the rest that follows (settling: per group)
  double settle_particle_steps = 0;
  double core_hours = 0;       ///< particle_steps / rate
  double peak_memory_mib = 0;  ///< from the particle count
};
/// `rate` is particle-steps/s per core. A repose member's run is its collapse, estimated as long as
/// a settling.
MemberEstimate estimate_member(const dem::SpreadConfig& c, double rate,
                               MemberKind kind = MemberKind::spread);

/// Writes DIR (atomically: nothing when anything fails): DIR/sweep.json (manifest, axes, members,
/// heap groups), DIR/members/<id>/config.toml, DIR/heaps/. A DIR planned from the same manifest
/// text is left as it is (returns false); a DIR holding anything else is an OutputError.
bool write_sweep_plan(const SweepPlan& plan, const fs::path& dir, const std::string& command_line);

/// Reads DIR/sweep.json and the members' configurations (InputError naming the file).
SweepPlan read_sweep_plan(const fs::path& dir);

enum class MemberState { not_started, running, done, interrupted, failed };
const char* state_name(MemberState s);

struct MemberStatus {
  MemberState state = MemberState::not_started;
  int exit_code = 0;
  std::string message;  ///< failed: the error; running: host and pid
  double wall_s = 0, particle_steps_per_s = 0;
  std::uint64_t steps = 0;
  /// From the member's checkpoint, when it has one: simulated time and the time it ends near.
  std::optional<double> time_s, end_estimate_s;
  std::string phase;
  std::optional<double> angle_deg;  ///< a done repose member's angle of repose
};
MemberStatus member_status(const fs::path& dir, const SweepMember& m);

/// The member's paths below DIR.
fs::path member_dir(const fs::path& dir, const SweepMember& m);
/// The member's output: DIR/members/<id>/layer.h5, or repose.h5 for a repose member.
fs::path member_output(const fs::path& dir, const SweepMember& m);
fs::path heap_file(const fs::path& dir, std::size_t group);

/// Settles heap group `group` unless its heap exists (under the group's lock; resumes the
/// settling's checkpoint). Returns true when it settled it here.
bool settle_heap_group(const fs::path& dir, const SweepPlan& plan, std::size_t group,
                       const SpreadRunner& run, const std::string& command_line);

/// Runs member `index` in this process: skipped when done; its heap settled first when missing;
/// resumed from its checkpoint when it has one (a repose member's collapse starts again from the
/// settled box). Writes its status; rethrows the member's error
/// after recording it as failed (or interrupted).
MemberStatus run_member(const fs::path& dir, const SweepPlan& plan, std::size_t index,
                        const SpreadRunner& run, const std::string& command_line);

/// Runs `indices` as child processes, `jobs` at a time: `argv(index)` is a member's command line
/// (the CLI: this program's `sweep run DIR --member K --threads T`). A failed member is recorded
/// and the others go on. `report` gets one line per finished member. Returns the number failed.
std::size_t run_members(const fs::path& dir, const SweepPlan& plan,
                        const std::vector<std::size_t>& indices, std::size_t jobs,
                        const std::function<std::vector<std::string>(std::size_t)>& argv,
                        const std::function<void(const std::string&)>& report);

/// Slurm job scripts for DIR: settle.sbatch (an array over the heap groups), members.sbatch (an
/// array over the members, --requeue, --signal=B:TERM@120: a member near its limit checkpoints
/// and is requeued to continue) and submit.sh (the settle array, then the members with
/// --dependency=afterok). Written to DIR/slurm/.
struct SlurmOptions {
  std::string partition, account, time = "04:00:00", mem = "4G";
  int cpus_per_task = 2;
  std::string program;  ///< the layerscope executable's absolute path
};
void write_slurm_scripts(const fs::path& dir, const SweepPlan& plan, const SlurmOptions& o);

/// The GNU parallel command line that runs DIR's members `jobs` at a time, after settling its
/// heaps.
std::string parallel_command(const fs::path& dir, const SweepPlan& plan, const std::string& program,
                             std::size_t jobs, int threads);

/// Collects every done member's layer into results/layers.h5 (/layers/<member id>, with the
/// member's swept values as attributes sweep_<key>), results/sweep.csv (member, swept keys, every
/// metric), results/study.toml (groups: the members' values of the keys other than the sweep
/// parameter; [sweep] over the parameter) and results/collect.json (what was collected and what
/// is missing or failed, with why). A repose sweep: results/repose.csv (member, swept keys, angle,
/// spread, height, feet, at rest) and results/collect.json. Returns the members not collected (id
/// and why).
std::vector<std::pair<std::string, std::string>> collect_sweep(const fs::path& dir,
                                                               const SweepPlan& plan,
                                                               const fs::path& results, bool force,
                                                               const std::string& command_line);

}  // namespace layerscope::studies
