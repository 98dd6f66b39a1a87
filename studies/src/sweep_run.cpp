// Running a sweep's members: heap groups under a lock, member status files, the local process
// pool (sweep.hpp).
#include <fcntl.h>
#include <fmt/format.h>
#include <hdf5.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <deque>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "layerscope/config_reader.hpp"
#include "layerscope/dem/repose.hpp"
#include "layerscope/error.hpp"
#include "layerscope/h5_util.hpp"
#include "layerscope/store.hpp"
#include "layerscope/studies/sweep.hpp"

extern char** environ;

namespace layerscope::studies {
namespace {

using json = nlohmann::ordered_json;
using Clock = std::chrono::steady_clock;

/// An exclusive advisory lock (flock) on a file, held while the object lives; waits for it.
class FileLock {
 public:
  explicit FileLock(const fs::path& p)
      : fd_(::open(p.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644)) {
    if (fd_ < 0)
      throw OutputError(
          fmt::format("{}: cannot open the lock file ({})", p.string(), std::strerror(errno)));
    while (::flock(fd_, LOCK_EX) != 0) {
      if (errno != EINTR)
        throw OutputError(fmt::format("{}: cannot lock ({})", p.string(), std::strerror(errno)));
    }
  }
  ~FileLock() { ::close(fd_); }
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;

 private:
  int fd_;
};

/// A process of this machine that still runs (not gone, not a zombie waiting to be reaped).
bool process_alive(int pid) {
  if (pid <= 0 || ::kill(pid, 0) != 0) return false;
  std::ifstream stat(fmt::format("/proc/{}/stat", pid));
  std::string line;
  std::getline(stat, line);
  const auto close = line.rfind(')');
  return close == std::string::npos || close + 2 >= line.size() || line[close + 2] != 'Z';
}

std::string host_name() {
  char h[256] = {};
  ::gethostname(h, sizeof h - 1);
  return h;
}

fs::path status_file(const fs::path& dir, const SweepMember& m) {
  return member_dir(dir, m) / "status.json";
}

void write_status(const fs::path& dir, const SweepMember& m, const json& j) {
  write_text_atomically(status_file(dir, m), true, j.dump(2) + "\n");
}

/// The status of a member that stopped before its end: why, and with which exit code.
json stopped_status(const SweepMember& m, MemberState state, int code, const std::string& why) {
  return {{"member", m.id}, {"state", state_name(state)}, {"exit_code", code}, {"message", why}};
}

/// The simulated time, phase and expected end of a checkpoint (empty when unreadable).
void checkpoint_progress(const fs::path& ckpt, MemberStatus& s) {
  if (!fs::exists(ckpt)) return;
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(ckpt.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) return;
  s.time_s = h5::read_double_attr(f, "time_s");
  if (H5Lexists(f, "scenario", H5P_DEFAULT) > 0) {
    const hid_t g = H5Gopen2(f, "scenario", H5P_DEFAULT);
    s.end_estimate_s = h5::read_double_attr(g, "spread_end_s");
    H5Gclose(g);
  }
  H5Fclose(f);
}

/// The caller's runner, or the plain dem::run_spread.
dem::SpreadResult run_spread(const SpreadRunner& run, const dem::SpreadConfig& c,
                             const dem::SpreadOptions& so) {
  return run ? run(c, so) : dem::run_spread(c, so);
}

dem::SpreadOptions member_options(const fs::path& dir, const SweepMember& m,
                                  const std::string& command_line) {
  dem::SpreadOptions so;
  so.output = member_output(dir, m).string();
  so.heap = heap_file(dir, m.heap_group).string();
  so.resume = fs::exists(so.output + ".checkpoint.h5");
  so.provenance["command_line"] = command_line;
  so.provenance["sweep"] = fs::absolute(dir).lexically_normal().string();
  so.provenance["sweep_member"] = m.id;
  for (const auto& [k, v] : m.keys)
    so.provenance["sweep " + k] = v.text;
  return so;
}

/// A spreading member's run from its settled heap: its layer and the done status.
json run_spread_member(const fs::path& dir, const SweepMember& m, const SpreadRunner& run,
                       const std::string& command_line) {
  const dem::SpreadResult r = run_spread(run, m.config, member_options(dir, m, command_line));
  return {{"steps", r.settle_steps + r.spread_steps},
          {"particle_steps_per_s", r.particle_steps_per_s},
          {"particles_in_bed", r.in_bed},
          {"particles_lost", r.lost}};
}

/// A repose member's test: its heap group's settled box collapsed and measured (dem repose).
json run_repose_member(const fs::path& dir, const SweepMember& m, const std::string& command_line) {
  dem::Particles box = dem::read_heap_file(heap_file(dir, m.heap_group).string(), &m.config);
  const dem::ReposeRun r = dem::measure_pour(m.config, std::move(box));
  std::map<std::string, std::string> prov = member_options(dir, m, command_line).provenance;
  dem::write_repose(member_output(dir, m).string(), r, true, prov);
  return {{"angle_deg", r.angle.angle_deg},
          {"spread_deg", r.angle.spread_deg},
          {"at_rest", r.at_rest},
          {"particles", r.angle.particles}};
}

}  // namespace

const char* state_name(MemberState s) {
  static constexpr const char* kNames[] = {"not started", "running", "done", "interrupted",
                                           "failed"};  // MemberState's order
  return kNames[static_cast<int>(s)];
}

MemberStatus member_status(const fs::path& dir, const SweepMember& m) {
  MemberStatus s;
  const fs::path f = status_file(dir, m);
  if (fs::exists(f)) {
    try {
      const json j = json::parse(read_config_file(f.string()));
      const std::string st = j.at("state").get<std::string>();
      for (int k = 0; k < 5; ++k)
        if (st == state_name(static_cast<MemberState>(k))) s.state = static_cast<MemberState>(k);
      s.exit_code = j.value("exit_code", 0);
      s.message = j.value("message", "");
      s.wall_s = j.value("wall_s", 0.0);
      s.steps = j.value("steps", std::uint64_t{0});
      s.particle_steps_per_s = j.value("particle_steps_per_s", 0.0);
      if (j.contains("angle_deg") && j["angle_deg"].is_number())
        s.angle_deg = j["angle_deg"].get<double>();
      if (s.state == MemberState::running) {
        const auto pid = j.value("pid", 0);
        const bool here = j.value("host", "") == host_name();
        if (here && !process_alive(pid)) {
          s.state = MemberState::interrupted;
          s.message = fmt::format("process {} on {} is gone (killed?); run it again to resume", pid,
                                  j.value("host", ""));
        } else {
          s.message = fmt::format("pid {} on {}", pid, j.value("host", ""));
        }
      }
    } catch (const std::exception& e) {
      s.state = MemberState::failed;
      s.message = fmt::format("{}: unreadable status ({})", f.string(), e.what());
    }
  }
  if (s.state == MemberState::done && !fs::exists(member_output(dir, m))) {
    s.state = MemberState::failed;
    s.message = fmt::format("{} is missing", member_output(dir, m).string());
  }
  checkpoint_progress(member_output(dir, m).string() + ".checkpoint.h5", s);
  return s;
}

bool settle_heap_group(const fs::path& dir, const SweepPlan& plan, std::size_t group,
                       const SpreadRunner& run, const std::string& command_line) {
  if (group >= plan.heap_groups.size())
    throw ConfigError(
        fmt::format("heap group {}: the sweep has {}", group, plan.heap_groups.size()));
  const fs::path heap = heap_file(dir, group);
  if (fs::exists(heap)) return false;
  FileLock lock(fs::path(heap.string() + ".lock"));
  if (fs::exists(heap)) return false;  // settled while we waited
  const SweepMember& m = plan.members[plan.heap_groups[group].front()];
  dem::SpreadOptions so;
  so.heap = heap.string();
  so.settle_only = true;
  so.resume = fs::exists(so.heap + ".checkpoint.h5");
  so.provenance["command_line"] = command_line;
  run_spread(run, m.config, so);
  return true;
}

MemberStatus run_member(const fs::path& dir, const SweepPlan& plan, std::size_t index,
                        const SpreadRunner& run, const std::string& command_line) {
  if (index >= plan.members.size())
    throw ConfigError(fmt::format("member {}: the sweep has {} (0 to {})", index,
                                  plan.members.size(), plan.members.size() - 1));
  const SweepMember& m = plan.members[index];
  if (const auto s = member_status(dir, m); s.state == MemberState::done) return s;
  const auto t0 = Clock::now();
  json st = {{"member", m.id},
             {"state", state_name(MemberState::running)},
             {"pid", ::getpid()},
             {"host", host_name()}};
  write_status(dir, m, st);
  try {
    settle_heap_group(dir, plan, m.heap_group, run, command_line);
    const json result = m.kind == MemberKind::repose ? run_repose_member(dir, m, command_line)
                                                     : run_spread_member(dir, m, run, command_line);
    st = {{"member", m.id},
          {"state", state_name(MemberState::done)},
          {"wall_s", std::chrono::duration<double>(Clock::now() - t0).count()}};
    st.update(result);
    write_status(dir, m, st);
  } catch (const Interrupted& e) {
    write_status(dir, m, stopped_status(m, MemberState::interrupted, exit_code(e), e.what()));
    throw;
  } catch (const std::exception& e) {
    write_status(dir, m, stopped_status(m, MemberState::failed, exit_code(e), e.what()));
    throw;
  }
  return member_status(dir, m);
}

std::size_t run_members(const fs::path& dir, const SweepPlan& plan,
                        const std::vector<std::size_t>& indices, std::size_t jobs,
                        const std::function<std::vector<std::string>(std::size_t)>& argv,
                        const std::function<void(const std::string&)>& report) {
  std::deque<std::size_t> todo(indices.begin(), indices.end());
  std::map<pid_t, std::pair<std::size_t, Clock::time_point>> running;
  std::size_t failed = 0, finished = 0;
  const auto start = Clock::now();
  const auto spawn = [&](std::size_t k) {
    std::vector<std::string> args = argv(k);
    std::vector<char*> cargs;
    for (auto& a : args)
      cargs.push_back(a.data());
    cargs.push_back(nullptr);
    pid_t pid = 0;
    if (const int rc = posix_spawn(&pid, cargs[0], nullptr, nullptr, cargs.data(), environ);
        rc != 0)
      throw OutputError(fmt::format("cannot start {} ({})", args[0], std::strerror(rc)));
    running[pid] = {k, Clock::now()};
  };
  while (!todo.empty() || !running.empty()) {
    while (!todo.empty() && running.size() < std::max<std::size_t>(1, jobs)) {
      spawn(todo.front());
      todo.pop_front();
    }
    int ws = 0;
    const pid_t pid = ::waitpid(-1, &ws, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      throw OutputError(fmt::format("waiting for the members: {}", std::strerror(errno)));
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const auto [k, t0] = it->second;
    running.erase(it);
    ++finished;
    const SweepMember& m = plan.members[k];
    MemberStatus s = member_status(dir, m);
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    std::string what;
    if (WIFSIGNALED(ws)) {
      what = fmt::format("killed by signal {}", WTERMSIG(ws));
      if (s.state == MemberState::running)  // it could not record it
        write_status(dir, m, stopped_status(m, MemberState::interrupted, 128 + WTERMSIG(ws), what));
      ++failed;
    } else if (WEXITSTATUS(ws) != 0) {
      what = fmt::format("exit {}: {}", WEXITSTATUS(ws), s.message);
      ++failed;
    } else {
      what = fmt::format("done in {:.1f} s", secs);
    }
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    const std::size_t left = todo.size() + running.size();
    const double eta =
        finished > 0 ? elapsed / static_cast<double>(finished) * static_cast<double>(left) : 0.0;
    report(fmt::format("[{}/{}] {}: {}; {} left, ETA {:.0f} s", finished, indices.size(), m.id,
                       what, left, eta));
  }
  return failed;
}

}  // namespace layerscope::studies
