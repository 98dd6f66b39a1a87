// Job scripts for Slurm and the GNU parallel command line of a sweep (sweep.hpp).
#include <fmt/format.h>
#include <sys/stat.h>

#include "layerscope/error.hpp"
#include "layerscope/store.hpp"
#include "layerscope/studies/sweep.hpp"

namespace layerscope::studies {
namespace {

/// A word for a shell command line, in single quotes when it needs them.
std::string shell_word(const std::string& s) {
  if (!s.empty() &&
      s.find_first_not_of(
          "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./=:@%+,") ==
          std::string::npos)
    return s;
  std::string q = "'";
  for (const char c : s)
    q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string sbatch_header(const SlurmOptions& o, const std::string& name, std::size_t array_size,
                          const fs::path& log_dir) {
  std::string h = "#!/bin/bash\n";
  h += fmt::format("#SBATCH --job-name={}\n#SBATCH --array=0-{}\n", name, array_size - 1);
  h += fmt::format("#SBATCH --cpus-per-task={}\n#SBATCH --mem={}\n#SBATCH --time={}\n",
                   o.cpus_per_task, o.mem, o.time);
  h += fmt::format("#SBATCH --output={}/{}_%A_%a.out\n", log_dir.string(), name);
  if (!o.partition.empty()) h += fmt::format("#SBATCH --partition={}\n", o.partition);
  if (!o.account.empty()) h += fmt::format("#SBATCH --account={}\n", o.account);
  return h;
}

void write_script(const fs::path& p, const std::string& text) {
  write_text_atomically(p, true, text);
  ::chmod(p.c_str(), 0755);
}

}  // namespace

void write_slurm_scripts(const fs::path& dir, const SweepPlan& plan, const SlurmOptions& o) {
  const fs::path sd = fs::absolute(dir / "slurm").lexically_normal();
  const fs::path adir = fs::absolute(dir).lexically_normal();
  fs::create_directories(sd / "logs");
  const std::string prog = shell_word(o.program), d = shell_word(adir.string());
  std::string settle = sbatch_header(o, "settle", plan.heap_groups.size(), sd / "logs");
  settle += fmt::format(
      "# One settled heap per heap group (the members depend on this array: afterok).\n"
      "export OMP_NUM_THREADS=$SLURM_CPUS_PER_TASK\n"
      "exec {} sweep run {} --settle-group \"$SLURM_ARRAY_TASK_ID\" --threads "
      "\"$SLURM_CPUS_PER_TASK\"\n",
      prog, d);
  std::string members = sbatch_header(o, "members", plan.members.size(), sd / "logs");
  members += fmt::format(
      "#SBATCH --requeue\n#SBATCH --signal=B:TERM@120\n"
      "# One member per array index. Near the time limit Slurm sends TERM to this script: the\n"
      "# member writes its checkpoint and stops (exit 7), and the task is requeued to continue.\n"
      "export OMP_NUM_THREADS=$SLURM_CPUS_PER_TASK\n"
      "{} sweep run {} --member \"$SLURM_ARRAY_TASK_ID\" --threads \"$SLURM_CPUS_PER_TASK\" &\n"
      "child=$!\n"
      "trap 'kill -TERM \"$child\" 2>/dev/null' TERM\n"
      "wait \"$child\"; rc=$?\n"
      "if [ \"$rc\" -gt 128 ]; then wait \"$child\"; rc=$?; fi  # (the first wait ended on TERM)\n"
      "if [ \"$rc\" -eq 7 ]; then\n"
      "  scontrol requeue \"${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}\"\n"
      "fi\n"
      "exit \"$rc\"\n",
      prog, d);
  const std::string submit = fmt::format(
      "#!/bin/bash\n# Submits the settle array, then the members with a dependency on it.\n"
      "set -euo pipefail\ncd {}\n"
      "settle=$(sbatch --parsable settle.sbatch)\n"
      "members=$(sbatch --parsable --dependency=afterok:\"${{settle%%;*}}\" members.sbatch)\n"
      "echo \"settle job $settle, members job $members ({} members, {} heap groups)\"\n",
      shell_word(sd.string()), plan.members.size(), plan.heap_groups.size());
  write_script(sd / "settle.sbatch", settle);
  write_script(sd / "members.sbatch", members);
  write_script(sd / "submit.sh", submit);
}

std::string parallel_command(const fs::path& dir, const SweepPlan& plan, const std::string& program,
                             std::size_t jobs, int threads) {
  const std::string prog = shell_word(program);
  const std::string d = shell_word(fs::absolute(dir).lexically_normal().string());
  return fmt::format(
      "{} sweep run {} --settle-all --threads {} && parallel --jobs {} --halt never "
      "OMP_NUM_THREADS={} {} sweep run {} --member {{}} --threads {} ::: $(seq 0 {})",
      prog, d, static_cast<std::size_t>(threads) * jobs, jobs, threads, prog, d, threads,
      plan.members.size() - 1);
}

}  // namespace layerscope::studies
