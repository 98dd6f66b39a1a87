#pragma once
/// DEM simulation: spheres with the composed contact law, plane walls, periodic in y, gravity,
/// cell lists with a Verlet skin, velocity-Verlet time loop with named phases
/// (docs/architecture.md):
///   first half kick and drift → move prescribed walls → neighbour update when the skin is
///   exceeded → forces (pairs, then walls) → guard → second half kick → advance time.
/// Pair forces are accumulated without atomics and in an order fixed by the particle indices alone,
/// so results are bit-identical for any thread count: particles are split into fixed chunks of
/// SimulationSettings::force_chunk_particles indices; a pair whose partners share a chunk adds to
/// both directly (chunks run in parallel), a pair that crosses chunks leaves its partner's share in
/// a slot that the partner adds afterwards, in pair order.
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "layerscope/dem/contact/law.hpp"
#include "layerscope/dem/particles.hpp"
#include "layerscope/dem/roller.hpp"
#include "layerscope/dem/walls.hpp"

namespace layerscope::dem {

namespace batch {
struct KickArrays;      // the integrator's arrays (pair_batch.hpp)
struct ParticleArrays;  // the pair lanes' particle arrays (pair_batch.hpp)
struct PackedCells;     // the neighbour search's packed copy (pair_batch.hpp)
}  // namespace batch
struct CellGrid;  // the neighbour search's cells (neighbour_list.cpp)  // namespace batch

/// Plane wall through `point` with unit `normal` pointing into the domain; prescribed velocity.
struct PlaneWall {
  Vec3 point, normal{0, 0, 1};
  Vec3 velocity;
  std::string name = "plane";
};

/// Periodic in y with period L_y ≥ the largest interaction diameter 2·R_max + range. A period of
/// fewer than three interaction diameters (with the largest skins) is narrow: a pair may then
/// interact through more than one image, so each listed pair carries its image m (separation
/// y_j − y_i + m·L_y, positions unwrapped) and runs in the scalar kernel; a particle never
/// interacts with its own image.
struct Domain {
  double period_y_m = 1e-3;  ///< periodic width (y ∈ [0, L_y)); 0: not periodic
  Vec3 gravity{0, 0, -9.81};
};

struct SimulationSettings {
  double dt_s = 0;       ///< 0: the critical time step of the law (A.10)
  double skin_m = 2e-6;  ///< Verlet skin; rebuild when a particle moved > skin/2
  /// Adaptive skin: at each neighbour build particle i gets its own half-skin
  /// s_i = clamp(1.5 |v_i| · skin_lookahead_steps · dt, skin/2, skin_max_factor · skin/2) and
  /// pairs are listed within R_i + R_j + range + s_i + s_j; the list is rebuilt when two
  /// particles' displacements beyond their own s_i sum to more than zero (still exact). A few
  /// flung particles then no longer set the rebuild rate of the whole bed. skin_max_factor = 1:
  /// a uniform skin.
  double skin_lookahead_steps = 40;
  double skin_max_factor = 16;
  /// Re-sort the particles by cell every this many neighbour builds (memory locality); 0: never.
  /// Only for at least `resort_min_particles` particles (indices change when sorting).
  int resort_every_builds = 25;
  std::size_t resort_min_particles = 1000;
  /// The re-sort orders cells by strip, then as the build numbers them (x slowest, then z, then
  /// y): the periodic width is cut into floor(width / resort_strip_m) strips (at least one), so
  /// a particle's partners lie within about one strip's slab of particles of it in index,
  /// whatever the width (the records they read stay in the cache). 0: one strip.
  double resort_strip_m = 1e-3;
  double overlap_limit_fraction = 0.5;  ///< guard: stop when overlap > fraction · min radius
  /// Particles per force chunk (the unit of the fixed summation order; see the class comment);
  /// 0: from the particle count alone (about 24 chunks of 256 to 4096). Results depend on it in
  /// the last bits, never on the number of threads.
  std::size_t force_chunk_particles = 0;
  /// Each chunk's pairs in contact at the last split run in the SIMD lanes' dense form, the rest
  /// in the sparse form, where a contact costs more. When an evaluation finds more than
  /// resplit_min_contacts + (dense pairs)/8 contacts in the sparse parts (after a build of a bed
  /// at rest all of them: the histories are all fresh) they join the dense parts; SIZE_MAX:
  /// never (the split is then made at builds only). Results depend on it in the last bits, never
  /// on the threads.
  std::size_t resplit_min_contacts = 512;
  /// Contacts evaluated in SIMD lanes (bit-identical to the scalar kernel; false: scalar).
  bool vectorised_pairs = true;
};

/// Extra named state a driver (e.g. the spreading scenario) stores in a checkpoint beside the
/// simulation: numbers as attributes and arrays as datasets under /scenario.
struct CheckpointExtra {
  std::map<std::string, double> numbers;
  std::map<std::string, std::vector<double>> arrays;
  std::map<std::string, std::string> texts;
};

struct PairContact {
  std::uint32_t i = 0, j = 0;  ///< particle indices (i < j)
  ContactHistory history;
  std::int32_t image = 0;  ///< narrow periods: j's image, separation y_j − y_i + image·L_y
};

/// Pair histories as structure of arrays (the SIMD lanes read and write them contiguously):
/// tangential and rolling springs, stick flags as 1.0 / 0.0.
struct PairHistories {
  std::vector<double> tsx, tsy, tsz, rsx, rsy, rsz, tstick, rstick;
  void assign_fresh(std::size_t n);
  ContactHistory get(std::size_t k) const;
  void set(std::size_t k, const ContactHistory& h);
  void set_fresh(std::size_t k);
  /// Copies entry q of `from` to entry k.
  void copy(std::size_t k, const PairHistories& from, std::size_t q);
  std::vector<std::vector<double>*> arrays();
};

class Simulation {
 public:
  Simulation(Particles particles, ContactLaw law, Domain domain, SimulationSettings settings = {});

  void add_wall(const PlaneWall& w);
  /// Adds the tessellated roller (at most one). Its contact history is kept per particle, so a
  /// particle crossing a facet edge keeps its tangential and rolling springs; secondary contacts
  /// of the same particle (two facets at once, rare) are evaluated without history.
  void set_roller(const Roller& r);
  /// Adds a rigid blade (at most one; a spreader is a roller or a blade, both are allowed).
  void set_blade(const Blade& b);
  /// Force (N) and torque about the roller centre (N·m) exerted by the particles on the roller
  /// at the last force evaluation.
  Vec3 roller_force() const { return roller_force_; }
  Vec3 roller_torque() const { return roller_torque_; }
  const ContactHistory& roller_history(std::size_t particle) const {
    return roller_history_[particle];
  }
  /// Removes a plane wall by name (e.g. a settling wall); false if there is none by that name.
  bool remove_wall(const std::string& name);
  /// Adds particles between steps (a hopper's release). Each must be clear of every particle and
  /// wall by more than the interaction range, so that its force is its weight alone (set here);
  /// the neighbour list is rebuilt at the next evaluation. ConfigError when a new radius would
  /// change whether the period is narrow.
  void add_particles(const Particles& more);
  /// Removes the particles with keep[i] == 0 between steps (lost particles). Pair histories,
  /// wall and roller histories and neighbour lists of the others are kept, so the run goes on
  /// exactly as it would have; returns the number removed.
  std::size_t remove_particles(const std::vector<std::uint8_t>& keep);
  const std::vector<PlaneWall>& walls() const { return walls_; }
  /// One velocity-Verlet step (the phase order above).
  void step();
  /// `steps` steps; the same results as calling step() that many times, with each step's second
  /// half kick and the next one's first half kick done in one pass over the particles. Throws
  /// AnalysisError on runaway overlap (the state is then that of the step's forces) or a
  /// non-finite position or force (the kicks of that step may have run: not a step's state).
  void run(std::size_t steps);

  double time_s() const { return time_; }
  std::uint64_t steps_done() const { return step_; }
  double dt_s() const { return dt_; }
  const Particles& particles() const { return p_; }
  Particles& particles() { return p_; }
  const ContactLaw& law() const { return law_; }
  /// The listed pairs (i < j, sorted by i, j, image) with their histories (a copy, for tests
  /// and tools).
  std::vector<PairContact> pairs() const;
  std::size_t pair_count() const { return pair_i_.size(); }
  std::size_t neighbour_builds() const { return builds_; }
  /// Force plans re-split between builds (contacts made since the last split moved to the dense
  /// lanes; after a build of a bed at rest, all of them).
  std::size_t plan_resplits() const { return resplits_; }
  /// Wall-clock seconds spent per phase since construction.
  struct PhaseTimes {
    double pairs = 0, walls = 0, neighbours = 0, integration = 0;
  };
  const PhaseTimes& phase_times() const { return times_; }
  /// Kinetic (translational + rotational) energy (J).
  double kinetic_energy() const;
  /// Elastic energy of the normal springs, ½ k g² over overlapping pairs and wall contacts (J).
  double spring_energy() const;
  /// Minimum-image separation x_j − x_i.
  Vec3 separation(std::size_t i, std::size_t j) const;
  /// The period is narrow (Domain): pairs carry their image.
  bool narrow_period() const { return narrow_; }
  /// Forces only (no motion): recomputes F and M for the current state (for tests).
  void compute_forces();

  /// Writes the whole dynamic state (particles with forces, pair list with histories, wall and
  /// roller histories, wall poses, neighbour reference positions, time, step) to HDF5, atomically.
  /// `config` (the resolved configuration text) is stored as an attribute.
  void save_checkpoint(const std::string& path, const std::string& config, bool force,
                       const CheckpointExtra& extra = {}) const;
  /// The driver state stored by save_checkpoint, and the config text.
  static CheckpointExtra read_checkpoint_extra(const std::string& path);
  static std::string read_checkpoint_config(const std::string& path);
  /// Rebuilds a simulation from a checkpoint written by save_checkpoint with the same law,
  /// domain, settings and walls (walls are added by the caller before `resume`... see .cpp).
  /// Continuing it gives results bit-identical to the uninterrupted run.
  static Simulation load_checkpoint(const std::string& path, ContactLaw law, Domain domain,
                                    SimulationSettings settings,
                                    const std::vector<PlaneWall>& walls,
                                    const std::optional<Roller>& roller,
                                    const std::optional<Blade>& blade = std::nullopt);

 private:
  /// The kicks forces() does block by block after the forces (run()): none; the second half
  /// kick of a step; that, the next step's first half kick and its drift.
  enum class Kicks { none, second_half, fused_with_next_step };
  /// One force evaluation as its phases: neighbour update when the skin is exceeded, pair phase,
  /// walls phase (gather, wall contacts, guard, `kicks`), re-split of the force plan.
  void forces(Kicks kicks);
  void update_neighbours();  // build_neighbours() when skin_exceeded()
  /// Gravity and the pair forces into acc_ (pair_phase.cpp); returns the sparse parts' contacts.
  std::size_t pair_phase(bool drift_records, std::size_t resorts);
  /// acc_ gathered into the force arrays, wall contacts, guard and kicks (wall_phase.cpp).
  void wall_phase(Kicks kicks);
  void resplit_if_many_sparse_contacts(std::size_t sparse_contacts);
  batch::KickArrays kick_arrays(bool drift);  // the integrator's arrays (records when drift)
  batch::ParticleArrays particle_arrays();    // the lanes' particle arrays (records when used)
  /// The neighbour list's build as its phases (neighbour_list.cpp).
  void build_neighbours();
  void check_finite_positions() const;  // AnalysisError naming a particle without a cell
  void resort_if_due();                 // resort_by_cell every resort_every_builds builds
  double assign_half_skins();           // each s_i from its speed; returns the largest
  /// Counting sort of the particles into the grid's cells and their packed copy in cell order.
  batch::PackedCells pack_by_cell(const CellGrid& grid);
  void find_pairs(const CellGrid& grid, const batch::PackedCells& cells);  // into scratch.found
  std::size_t sort_found_pairs();  // scratch ni, nj in (i, j) order; returns their count
  /// Narrow periods: every (i, j, image) within the cut-off into scratch ni, nj, nm in
  /// (i, j, image) order (no self-images); returns their count.
  std::size_t find_image_pairs(const CellGrid& grid, const batch::PackedCells& cells);
  /// Each new pair's history source in the old list (scratch src; kFresh for a new pair).
  void match_history_sources(std::size_t total);
  void match_image_history_sources(std::size_t total);  // the same with images
  void build_force_plan(const std::vector<std::uint32_t>* src = nullptr);
  void plan_targets();  // build_force_plan's slots and prefetch span for the current order
  /// The sparse parts' pairs in contact at the last evaluation (live flags) moved into the dense
  /// parts (force plan kept otherwise).
  void resplit();
  /// The pair list and its histories in the order ord (pair k takes pair ord[k]'s place).
  void permute_pairs(const std::vector<std::uint32_t>& ord);
  std::uint64_t pair_key(std::uint32_t q) const {  // pair q's place in (i, j) order
    return (static_cast<std::uint64_t>(pair_i_[q]) << 32) | pair_j_[q];
  }
  std::int32_t pair_image(std::size_t q) const { return narrow_ ? pair_m_[q] : 0; }
  bool pair_before(std::uint32_t a, std::uint32_t b) const {  // (i, j, image) order
    const std::uint64_t ka = pair_key(a), kb = pair_key(b);
    return ka != kb ? ka < kb : pair_image(a) < pair_image(b);
  }
  /// Pair q's separation x_j − x_i: through its image (narrow), else the minimum image.
  Vec3 pair_separation(std::size_t q) const;
  std::vector<std::uint32_t> key_order() const;  // the pair list's permutation to (i, j) order
  void key_order(std::vector<std::uint32_t>& ord) const;  // the same into ord
  void restore_key_order();
  void sort_pairs_by_key();  // the pair list sorted by (i, j) whatever its order (not split)
  void resort_by_cell(double reach);
  /// `largest`: the largest excess displacement − s_i when already known (the drift finds it).
  bool skin_exceeded(std::optional<double> largest = std::nullopt) const;
  void refresh_touch();

  Particles p_;
  ContactLaw law_;
  LawConstants constants_;
  Domain domain_;
  SimulationSettings settings_;
  std::vector<PlaneWall> walls_;
  std::vector<std::vector<ContactHistory>> wall_history_;  // [wall][particle]
  std::optional<Roller> roller_;
  std::vector<ContactHistory> roller_history_;  // [particle]
  std::optional<Blade> blade_;
  std::vector<ContactHistory> blade_history_;  // [particle]
  std::vector<Vec3> roller_f_, roller_t_;      // per particle, summed in order
  // Per particle: bit w set when wall w's history may be in use, kRollerBit / kBladeBit for the
  // roller (history and share of its force) and the blade; a clear bit means a fresh history.
  static constexpr std::size_t kMaxWalls = 30;
  static constexpr std::uint32_t kRollerBit = 1u << 30, kBladeBit = 1u << 31;
  std::vector<std::uint32_t> touch_;
  Vec3 roller_force_, roller_torque_;
  double force_time_ = 0;
  std::vector<std::uint32_t> pair_i_, pair_j_;  // the pair list (order: chunk_split_)
  bool narrow_ = false;                         // a narrow period (Domain): pairs carry their image
  std::vector<std::int32_t> pair_m_;            // narrow: per pair, j's image (else empty)
  PairHistories histories_, spare_histories_;   // the spare receives the next build's histories
  static constexpr std::uint32_t kFresh = UINT32_MAX;  // a new pair's history source (none)
  // Per pair: 0 when its history is fresh for certain (reset and not in contact since), so the
  // sparse lanes neither read nor rewrite it; 1 when it may be in use.
  std::vector<std::uint8_t> pair_live_;
  // The particles' copy as records for the AVX2 and AVX-512 lanes (batch::aligned_records), written
  // by the drift (or by compute_forces when not valid: first evaluation, after a re-sort).
  std::vector<double> records_;
  bool records_valid_ = false;
  std::size_t resorts_ = 0;   // re-sorts by cell so far (they invalidate the records)
  bool uses_records() const;  // the AVX2 and AVX-512 pair lanes read the records
  void refresh_records();
  struct BuildScratch {  // build_neighbours' buffers, kept between builds
    std::vector<std::uint32_t> head, order, cid, start, js, ni, nj, src, ord, fill;
    std::vector<std::int32_t> nm;                   // narrow: images, beside ni, nj
    std::vector<double> px, py, pz, pr;             // packed copy, in cell order
    std::vector<std::vector<std::uint64_t>> found;  // per thread: (i << 32) | j
  };
  BuildScratch build_scratch_;
  // Force plan (build_force_plan): pairs of chunk c are [chunk_pair_[c], chunk_pair_[c + 1]);
  // pair k adds partner j's share to record pair_target_[k] of acc_: j itself, or, crossing
  // chunks, a slot record n + s after the particles' (written by that pair alone), and particle p
  // adds the slots [cross_start_[p], cross_start_[p + 1]) in order.
  std::size_t chunk_ = 1;  // particles per chunk (build_force_plan)
  // Within chunk c, the pairs in contact at the last build (reference positions) come first,
  // [chunk_pair_[c], chunk_split_[c]), then the others, each part in (i, j) order: the lanes
  // take the first part in their dense form and the rest in their sparse form.
  std::vector<std::uint32_t> chunk_pair_, chunk_split_, pair_target_, cross_start_;
  std::vector<double> pair_sqrt_m_;  // per pair sqrt(m*) for the lanes (plan_targets)
  std::size_t prefetch_ahead_ = 0;   // particles ahead of partner i whose records are prefetched
  bool split_ = false;  // the list is in the split order of chunk_split_ (else in (i, j) order)
  std::size_t split_chunk_ = 0;  // the chunk size the split refers to
  std::size_t dense_pairs_ = 0;  // pairs in the dense parts
  std::size_t resplits_ = 0;     // resplit() calls so far
  struct Acc {
    double fx, fy, fz, tx, ty, tz;
  };
  /// A wall contact found in the walls phase, evaluated in a block of lanes after its thread's
  /// particles: partner, kind, history (none: a roller contact after the deepest, fresh every
  /// step), normal, gap, the wall's velocity at the contact and (roller) the contact point.
  struct WallEntry {
    enum Kind : std::uint8_t { plane, roller_first, roller, blade };
    std::int32_t i;
    Kind kind;
    ContactHistory* history;
    Vec3 n;
    double gap;
    Vec3 v, point;
  };
  struct alignas(64) WallList {  // one cache line per thread's header (no false sharing)
    std::vector<WallEntry> v;
  };
  std::vector<WallList> wall_entries_;                    // per thread, kept between steps
  std::vector<std::vector<std::uint32_t>> roller_touch_;  // per wall block: particles on the roller
  std::vector<Acc> acc_;              // per particle, then per slot: pair sums (compute_forces)
  std::vector<double> x0_, y0_, z0_;  // positions at the last build
  std::vector<double> half_skin_;     // per particle: its half-skin s_i at the last build
  double dt_ = 0, time_ = 0, r_max_ = 0;
  double r_min_ = 0;         ///< smallest radius at the last neighbour build (guard pre-test)
  double inv_period_y_ = 0;  ///< 1 / domain period in y (0: not periodic)
  std::uint64_t step_ = 0;
  std::size_t builds_ = 0;
  bool forces_valid_ = false;
  /// LAMMPS's setup evaluation (tangential_history "always"): the first force evaluation of a
  /// fresh simulation grows no history spring (history time step 0).
  bool setup_evaluation_ = false;
  double history_dt() const { return setup_evaluation_ ? 0.0 : dt_; }
  std::optional<double> drift_excess_;  // the last drift's largest skin excess (compute_forces)
  std::size_t first_bad_pair_ = SIZE_MAX, first_nonfinite_ = SIZE_MAX;  // guard findings
  std::size_t first_bad_wall_ = SIZE_MAX;
  /// The guard's finding on a wall: particle, overlap (m), wall kind and plane index.
  struct WallOverlap {
    enum Kind : std::uint8_t { none, plane, roller, roller_inside, blade, blade_inside };
    std::size_t i;
    double overlap;
    Kind kind;
    int wall;
  };
  WallOverlap bad_wall_{SIZE_MAX, 0.0, WallOverlap::none, 0};
  std::string wall_overlap_message() const;  // the guard's words on bad_wall_
  PhaseTimes times_;
};

}  // namespace layerscope::dem
