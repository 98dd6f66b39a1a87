// `layerscope sweep`: plan a parameter sweep of the spreading scenario, run its members here or
// hand them to Slurm or GNU parallel, follow them, and collect their layers for a report.
#include <fmt/format.h>
#include <omp.h>
#include <spdlog/spdlog.h>

#include <charconv>
#include <iostream>
#include <memory>

#include "commands/commands.hpp"
#include "commands/common.hpp"
#include "commands/dem_run.hpp"
#include "layerscope/error.hpp"
#include "layerscope/studies/sweep.hpp"

namespace layerscope::cli {
namespace {

struct SweepCli {
  std::string manifest, dir, results, member, partition, account, time = "04:00:00", mem = "4G";
  std::size_t jobs = 1, settle_group = 0;
  int threads = 0, cpus_per_task = 2;
  double rate = 1.4e7;
  bool force = false, settle_all = false, has_settle_group = false;
};

/// This program, for the members' command lines and the job scripts.
std::string program_path() {
  std::error_code ec;
  const auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("layerscope") : p.string();
}

void run_plan(const SweepCli& o) {
  const auto plan = studies::load_sweep_manifest(o.manifest);
  const bool written = studies::write_sweep_plan(plan, o.dir, command_line());
  double total_ps = 0, total_ch = 0, peak = 0;
  std::string rows;
  for (const auto& m : plan.members) {
    const auto e = studies::estimate_member(m.config, o.rate, plan.kind);
    total_ps += e.particle_steps, total_ch += e.core_hours,
        peak = std::max(peak, e.peak_memory_mib);
    rows += fmt::format(
        "  {:<34} heap h{}  {:>7} particles  {:9.3g} particle-steps  {:7.3f} core-h  {:5.0f} MiB\n",
        m.id, m.heap_group, m.config.particle_count(), e.particle_steps, e.core_hours,
        e.peak_memory_mib);
  }
  double settle_ps = 0;
  for (const auto& g : plan.heap_groups)
    settle_ps +=
        studies::estimate_member(plan.members[g.front()].config, o.rate).settle_particle_steps;
  std::cout << fmt::format(
      "sweep {}: {} {}members, {} heap group(s){}\n{}"
      "total: {:.3g} particle-steps {} + {:.3g} settling the heaps = {:.1f} core-hours "
      "at {:.3g} particle-steps/s per core\n"
      "  (the rate is --rate-per-core: by default the engine's bench_dem_seed figure on an AMD "
      "EPYC Zen 5 core; measure this machine's with build/bench/bench_dem_seed); peak memory "
      "per member about {:.0f} MiB\n",
      o.dir, plan.members.size(),
      plan.kind == studies::MemberKind::repose ? "angle-of-repose " : "", plan.heap_groups.size(),
      written ? "" : " (already planned from this manifest: left as it was)", rows, total_ps,
      plan.kind == studies::MemberKind::repose ? "collapsing" : "spreading", settle_ps,
      total_ch + settle_ps / o.rate / 3600.0, o.rate, peak);
}

std::vector<std::size_t> member_indices(const studies::SweepPlan& plan, const std::string& which) {
  std::vector<std::size_t> out;
  if (which.empty()) {
    for (const auto& m : plan.members)
      out.push_back(m.index);
    return out;
  }
  for (const auto& m : plan.members)
    if (m.id == which) return {m.index};
  std::size_t k = 0;
  const auto r = std::from_chars(which.data(), which.data() + which.size(), k);
  if (r.ec != std::errc{} || r.ptr != which.data() + which.size() || k >= plan.members.size())
    throw ConfigError(fmt::format("--member {}: neither a member id nor an index 0 to {}", which,
                                  plan.members.size() - 1));
  return {k};
}

void run_run(const SweepCli& o) {
  const auto plan = studies::read_sweep_plan(o.dir);
  if (o.threads > 0) omp_set_num_threads(o.threads);
  if (o.settle_all || o.has_settle_group) {
    for (std::size_t g = 0; g < plan.heap_groups.size(); ++g) {
      if (o.has_settle_group && g != o.settle_group) continue;
      const bool did =
          studies::settle_heap_group(o.dir, plan, g, run_spread_with_progress, command_line());
      std::cout << fmt::format("heap group {}: {}\n", g, did ? "settled" : "already settled");
    }
    if (o.has_settle_group && o.settle_group >= plan.heap_groups.size())
      throw ConfigError(fmt::format("--settle-group {}: the sweep has {} heap group(s)",
                                    o.settle_group, plan.heap_groups.size()));
    return;
  }
  if (!o.member.empty()) {
    const std::size_t k = member_indices(plan, o.member).front();
    const auto s = studies::run_member(o.dir, plan, k, run_spread_with_progress, command_line());
    std::cout << fmt::format("{}: {}\n", plan.members[k].id, studies::state_name(s.state));
    return;
  }
  const std::string prog = program_path();
  const int threads = o.threads > 0 ? o.threads : 1;
  std::vector<std::size_t> todo;
  for (const auto k : member_indices(plan, ""))
    if (studies::member_status(o.dir, plan.members[k]).state != studies::MemberState::done)
      todo.push_back(k);
  std::cout << fmt::format(
                   "sweep {}: {} of {} members to run, {} at a time with {} thread(s) each\n",
                   o.dir, todo.size(), plan.members.size(), o.jobs, threads)
            << std::flush;
  const auto argv = [&](std::size_t k) {
    return std::vector<std::string>{prog,
                                    "-q",
                                    "sweep",
                                    "run",
                                    o.dir,
                                    "--member",
                                    std::to_string(k),
                                    "--threads",
                                    std::to_string(threads)};
  };
  const std::size_t failed =
      studies::run_members(o.dir, plan, todo, o.jobs, argv, [](const std::string& line) {
        std::cout << line << "\n" << std::flush;
      });
  if (failed > 0)
    throw AnalysisError(
        fmt::format("{} of {} members failed or were stopped ('sweep status {}' says why)", failed,
                    todo.size(), o.dir));
}

void run_status(const SweepCli& o) {
  const auto plan = studies::read_sweep_plan(o.dir);
  std::size_t done = 0;
  double rate_sum = 0;
  std::size_t rated = 0;
  for (const auto& m : plan.members) {
    const auto s = studies::member_status(o.dir, m);
    std::string what = studies::state_name(s.state);
    if (s.state == studies::MemberState::done) {
      ++done;
      what += s.angle_deg
                  ? fmt::format(" in {:.1f} s (angle of repose {:.2f}°)", s.wall_s, *s.angle_deg)
                  : fmt::format(" in {:.1f} s ({:.3g} particle-steps/s)", s.wall_s,
                                s.particle_steps_per_s);
      if (s.particle_steps_per_s > 0) rate_sum += s.particle_steps_per_s, ++rated;
    } else if (s.state == studies::MemberState::failed) {
      what += fmt::format(" (exit {}): {}", s.exit_code, s.message);
    } else if (s.time_s) {
      what += fmt::format(" at t = {:.4g} ms", *s.time_s * 1e3);
      if (s.end_estimate_s && *s.end_estimate_s > 0)
        what += fmt::format(" of about {:.4g} ms ({:.0f} %)", *s.end_estimate_s * 1e3,
                            100.0 * std::min(1.0, *s.time_s / *s.end_estimate_s));
      if (!s.message.empty()) what += "; " + s.message;
    } else if (!s.message.empty()) {
      what += ": " + s.message;
    }
    std::cout << fmt::format("  {:<34} {}\n", m.id, what);
  }
  std::cout << fmt::format("{} of {} members done", done, plan.members.size());
  if (rated > 0 && done < plan.members.size()) {
    double left = 0;
    for (const auto& m : plan.members)
      if (studies::member_status(o.dir, m).state != studies::MemberState::done)
        left += studies::estimate_member(m.config, 1.0, plan.kind).particle_steps;
    std::cout << fmt::format(
        "; ETA of the rest at the measured {:.3g} particle-steps/s per member: {:.2g} h",
        rate_sum / static_cast<double>(rated),
        left / (rate_sum / static_cast<double>(rated)) / 3600.0);
  }
  std::cout << "\n";
  if (done < plan.members.size())
    throw AnalysisError(fmt::format("{}: {} of {} members are not done", o.dir,
                                    plan.members.size() - done, plan.members.size()));
}

void run_collect(const SweepCli& o) {
  const auto plan = studies::read_sweep_plan(o.dir);
  const auto missing = studies::collect_sweep(o.dir, plan, o.results, o.force, command_line());
  std::cout << fmt::format("collected {} of {} members into {}/{}\n",
                           plan.members.size() - missing.size(), plan.members.size(), o.results,
                           plan.kind == studies::MemberKind::repose
                               ? "{repose.csv, collect.json}"
                               : "{layers.h5, sweep.csv, study.toml, collect.json}");
  for (const auto& [id, why] : missing)
    std::cout << fmt::format("  missing {}: {}\n", id, why);
}

}  // namespace

void add_sweep(CLI::App& app) {
  auto o = std::make_shared<SweepCli>();
  auto* sw = app.add_subcommand("sweep",
                                "Parameter sweeps of the spreading simulation: plan, run (here, "
                                "Slurm, GNU parallel), status, collect");
  sw->require_subcommand(1);
  auto* plan = sw->add_subcommand(
      "plan", "Expand a sweep manifest (TOML) into member directories and print the cost estimate");
  plan->add_option("manifest", o->manifest, "Sweep manifest (TOML)")
      ->required()
      ->check(CLI::ExistingFile);
  plan->add_option("-o,--output-dir", o->dir, "Sweep directory to create")->required();
  plan->add_option("--rate-per-core", o->rate,
                   "Particle-steps/s per core assumed for the estimates")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  plan->callback([o] { run_plan(*o); });

  auto* run = sw->add_subcommand(
      "run", "Run the unfinished members (or one), resuming any from its checkpoint");
  run->add_option("dir", o->dir, "Sweep directory")->required()->check(CLI::ExistingDirectory);
  run->add_option("--member", o->member, "One member: its id or index (e.g. $SLURM_ARRAY_TASK_ID)");
  run->add_option("--jobs,-j", o->jobs, "Members run at once (child processes)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  run->add_option("--threads,-t", o->threads,
                  "OpenMP threads per member (default: $OMP_NUM_THREADS or all; 1 for --jobs > 1)");
  run->add_flag("--settle-all", o->settle_all, "Only settle every heap group that has no heap yet");
  run->add_option_function<std::size_t>(
      "--settle-group", [o](std::size_t g) { o->settle_group = g, o->has_settle_group = true; },
      "Only settle this heap group (e.g. $SLURM_ARRAY_TASK_ID)");
  run->callback([o] { run_run(*o); });

  auto* sl = sw->add_subcommand(
      "slurm", "Write DIR/slurm/{settle.sbatch, members.sbatch, submit.sh} for a Slurm cluster");
  sl->add_option("dir", o->dir, "Sweep directory")->required()->check(CLI::ExistingDirectory);
  sl->add_option("--partition", o->partition, "Slurm partition");
  sl->add_option("--account", o->account, "Slurm account");
  sl->add_option("--time", o->time,
                 "Time limit per job (H:M:S); a member near it checkpoints and is requeued")
      ->capture_default_str();
  sl->add_option("--cpus-per-task", o->cpus_per_task, "OpenMP threads per member")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  sl->add_option("--mem", o->mem, "Memory per job")->capture_default_str();
  sl->callback([o] {
    const auto p = studies::read_sweep_plan(o->dir);
    studies::SlurmOptions so{o->partition, o->account,       o->time,
                             o->mem,       o->cpus_per_task, program_path()};
    studies::write_slurm_scripts(o->dir, p, so);
    std::cout << fmt::format(
        "wrote {0}/slurm/{{settle.sbatch, members.sbatch, submit.sh}}: submit with bash "
        "{0}/slurm/submit.sh\n",
        o->dir);
  });

  auto* par =
      sw->add_subcommand("parallel", "Print the GNU parallel command line that runs the sweep");
  par->add_option("dir", o->dir, "Sweep directory")->required()->check(CLI::ExistingDirectory);
  par->add_option("--jobs,-j", o->jobs, "Members run at once")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  par->add_option("--threads,-t", o->threads, "OpenMP threads per member (default 1)");
  par->callback([o] {
    const auto p = studies::read_sweep_plan(o->dir);
    std::cout << studies::parallel_command(o->dir, p, program_path(), o->jobs,
                                           o->threads > 0 ? o->threads : 1)
              << "\n";
  });

  auto* st = sw->add_subcommand("status",
                                "Each member: done, running (progress), failed (why) or not "
                                "started; exit 0 only when all are done");
  st->add_option("dir", o->dir, "Sweep directory")->required()->check(CLI::ExistingDirectory);
  st->callback([o] { run_status(*o); });

  auto* co = sw->add_subcommand(
      "collect", "Every done member's layer into one HDF5 file, a CSV table and a study manifest");
  co->add_option("dir", o->dir, "Sweep directory")->required()->check(CLI::ExistingDirectory);
  co->add_option("-o,--output-dir", o->results, "Results directory")->required();
  co->add_flag("--force", o->force, "Replace an existing results directory");
  co->callback([o] { run_collect(*o); });
}

}  // namespace layerscope::cli
