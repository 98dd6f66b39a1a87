// Collecting a sweep's layers into one file, one table and a study manifest (sweep.hpp).
#include <fmt/format.h>
#include <hdf5.h>

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>

#include "layerscope/dem/repose.hpp"
#include "layerscope/error.hpp"
#include "layerscope/reports/compare.hpp"
#include "layerscope/reports/format.hpp"
#include "layerscope/reports/study.hpp"
#include "layerscope/stats.hpp"
#include "layerscope/store.hpp"
#include "layerscope/studies/sweep.hpp"

namespace layerscope::studies {
namespace {

using json = nlohmann::ordered_json;

/// The swept text values as string attributes sweep_<key> of /layers/<id> (the numeric ones go
/// through LayerInfo::parameters, which the layer writer stores as float64 sweep_<key>).
void write_text_sweep_attributes(const fs::path& file, const SweepMember& m) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (f < 0) throw OutputError(fmt::format("{}: cannot reopen", file.string()));
  const hid_t g = H5Gopen2(f, ("layers/" + m.id).c_str(), H5P_DEFAULT);
  bool ok = g >= 0;
  for (const auto& [k, v] : m.keys) {
    if (!ok) break;
    if (v.number) continue;
    const std::string name = "sweep_" + k;
    const hid_t sp = H5Screate(H5S_SCALAR);
    const hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, v.text.size() + 1);
    const hid_t a = H5Acreate2(g, name.c_str(), t, sp, H5P_DEFAULT, H5P_DEFAULT);
    ok = a >= 0 && H5Awrite(a, t, v.text.c_str()) >= 0;
    if (a >= 0) H5Aclose(a);
    H5Tclose(t);
    H5Sclose(sp);
  }
  if (g >= 0) H5Gclose(g);
  H5Fclose(f);
  if (!ok)
    throw OutputError(
        fmt::format("{}: cannot write the sweep attributes of {}", file.string(), m.id));
}

/// The group of a member in the collected study: its values of every key but the parameter.
std::string group_of(const SweepPlan& plan, const SweepMember& m) {
  std::string g;
  for (const auto& [k, v] : m.keys) {
    if (k == plan.parameter) continue;
    g += (g.empty() ? "" : ", ") + k.substr(k.rfind('.') + 1) + " " + v.text;
  }
  if (!m.case_label.empty()) g = m.case_label + (g.empty() ? "" : " (" + g + ")");
  return g.empty() ? "all" : g;
}

std::string toml_string(const std::string& s) {
  return json(s).dump();  // a TOML basic string
}

std::string study_manifest(const SweepPlan& plan, const std::vector<const SweepMember*>& done) {
  const std::string pname = plan.parameter.substr(plan.parameter.rfind('.') + 1);
  std::string t = fmt::format(
      "# Study manifest written by `layerscope sweep collect`: `layerscope report study.toml -o "
      "report/` draws it.\n[study]\ntitle = {}\nformats = [\"png\", \"svg\", \"pdf\"]\n",
      toml_string("sweep " + plan.manifest.filename().string()));
  for (const auto* m : done) {
    t += fmt::format("\n[[layers]]\nfile = \"layers.h5\"\nlayer = {}\ngroup = {}\n",
                     toml_string(m->id), toml_string(group_of(plan, *m)));
    for (const auto& [k, v] : m->keys)
      if (k == plan.parameter && v.number)
        t += fmt::format("params = {{ {} = {} }}\n", pname, reports::format_number(*v.number));
  }
  if (!plan.parameter.empty() && !done.empty()) {
    t += fmt::format(
        "\n[sweep]\nparameter = {}\naxis_label = {}\n"
        "metrics = [\"mean_um\", \"variance_um2\", \"coverage\", \"packing_fraction\"]\n",
        toml_string(pname), toml_string(reports::parameter_axis_label(plan.parameter)));
  }
  return t;
}

/// The member's value of `key` as written in the manifest (empty when it does not set it).
std::string key_text(const SweepMember& m, const std::string& key) {
  for (const auto& [k, v] : m.keys)
    if (k == key) return v.text;
  return "";
}

/// collect.json: what was collected and what is missing, with why.
json collect_record(const fs::path& dir, const std::vector<const SweepMember*>& done,
                    const std::vector<std::pair<std::string, std::string>>& missing,
                    const std::string& command_line) {
  json j = {{"sweep", fs::absolute(dir).lexically_normal().string()},
            {"layerscope", reports::version_json()},
            {"command_line", command_line},
            {"collected", json::array()},
            {"missing", json::array()}};
  for (const auto* m : done)
    j["collected"].push_back(m->id);
  for (const auto& [id, why] : missing)
    j["missing"].push_back({{"member", id}, {"why", why}});
  return j;
}

/// The done members, and the others with why.
std::vector<const SweepMember*> done_members(
    const fs::path& dir, const SweepPlan& plan,
    std::vector<std::pair<std::string, std::string>>& missing) {
  std::vector<const SweepMember*> done;
  for (const auto& m : plan.members) {
    const MemberStatus s = member_status(dir, m);
    if (s.state == MemberState::done) {
      done.push_back(&m);
      continue;
    }
    missing.emplace_back(
        m.id, std::string(state_name(s.state)) + (s.message.empty() ? "" : ": " + s.message));
  }
  if (done.empty())
    throw AnalysisError(
        fmt::format("{}: no member is done yet ('sweep status' tells)", dir.string()));
  return done;
}

/// A repose sweep's table: one row per done member (angles in degrees, lengths in mm).
void collect_repose(const fs::path& dir, const SweepPlan& plan,
                    const std::vector<const SweepMember*>& done, const fs::path& out,
                    const std::string& command_line) {
  std::vector<std::string> keys = plan.case_keys;
  keys.insert(keys.end(), plan.axes.begin(), plan.axes.end());
  std::string csv = reports::csv_preamble(
      {{"command", "sweep collect"}, {"sweep", fs::absolute(dir).string()}}, {}, command_line);
  // The surface energy and seed of every member, as columns of their own unless swept.
  const std::string kGamma = "material.surface_energy_mj_m2", kSeed = "seed";
  const bool gamma_column = std::find(keys.begin(), keys.end(), kGamma) == keys.end();
  const bool seed_column = std::find(keys.begin(), keys.end(), kSeed) == keys.end();
  std::vector<std::string> h = {"member"};
  h.insert(h.end(), keys.begin(), keys.end());
  if (gamma_column) h.push_back(kGamma);
  if (seed_column) h.push_back(kSeed);
  for (const char* c :
       {"angle_deg", "spread_deg", "height_mm", "foot_left_mm", "foot_right_mm", "at_rest"})
    h.emplace_back(c);
  csv += reports::join_csv(h);
  for (const auto* m : done) {
    bool at_rest = false;
    const dem::ReposeMeasurement r = dem::read_repose(member_output(dir, *m).string(), &at_rest);
    std::vector<std::string> row = {m->id};
    for (const auto& k : keys)
      row.push_back(key_text(*m, k));
    if (gamma_column) row.push_back(reports::format_number(m->config.surface_energy_mj_m2));
    if (seed_column) row.push_back(std::to_string(m->config.seed));
    for (const double v : {r.angle_deg, r.spread_deg, r.height_m * 1e3, r.radius_left_m * 1e3,
                           r.radius_right_m * 1e3})
      row.push_back(reports::format_number(v));
    row.emplace_back(at_rest ? "1" : "0");
    csv += reports::join_csv(row);
  }
  write_text_atomically(out / "repose.csv", false, csv);
}

}  // namespace

std::vector<std::pair<std::string, std::string>> collect_sweep(const fs::path& dir,
                                                               const SweepPlan& plan,
                                                               const fs::path& results, bool force,
                                                               const std::string& command_line) {
  std::vector<std::pair<std::string, std::string>> missing;
  const std::vector<const SweepMember*> done = done_members(dir, plan, missing);
  reports::OutputDirectory out(results, force);
  if (plan.kind == MemberKind::repose) {
    collect_repose(dir, plan, done, out.path(), command_line);
    write_text_atomically(out.path() / "collect.json", false,
                          collect_record(dir, done, missing, command_line).dump(2) + "\n");
    out.commit();
    return missing;
  }
  std::vector<LayerMap> layers;
  for (const auto* m : done) {
    auto maps = load_maps(member_output(dir, *m).string(), {});
    if (maps.size() != 1)
      throw InputError(fmt::format("{}: expected one layer, found {}",
                                   member_output(dir, *m).string(), maps.size()));
    maps[0].name = m->id;
    for (const auto& [k, v] : m->keys)
      if (v.number) maps[0].info.parameters[k] = *v.number;
    layers.push_back(std::move(maps[0]));
  }
  write_layers_h5(out.path() / "layers.h5", layers, false);
  for (const auto* m : done)
    write_text_sweep_attributes(out.path() / "layers.h5", *m);
  // The table: member, swept keys, every metric.
  const SummaryOptions so;
  std::string csv = reports::csv_preamble(
      {{"command", "sweep collect"}, {"sweep", fs::absolute(dir).string()}}, {}, command_line);
  std::vector<std::string> keys = plan.case_keys;
  keys.insert(keys.end(), plan.axes.begin(), plan.axes.end());
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const Summary s = summarize(layers[i], so);
    std::vector<std::string> row = reports::summary_csv_row(done[i]->id, s);
    if (i == 0) {
      std::vector<std::string> h = reports::summary_csv_header(s);
      h[0] = "member";
      h.insert(h.begin() + 1, keys.begin(), keys.end());
      csv += reports::join_csv(h);
    }
    std::vector<std::string> vals;
    for (const auto& k : keys)
      vals.push_back(key_text(*done[i], k));
    row.insert(row.begin() + 1, vals.begin(), vals.end());
    csv += reports::join_csv(row);
  }
  write_text_atomically(out.path() / "sweep.csv", false, csv);
  write_text_atomically(out.path() / "study.toml", false, study_manifest(plan, done));
  write_text_atomically(out.path() / "collect.json", false,
                        collect_record(dir, done, missing, command_line).dump(2) + "\n");
  out.commit();
  return missing;
}

}  // namespace layerscope::studies
