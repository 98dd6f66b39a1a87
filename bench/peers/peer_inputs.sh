# Sourced by run_peers.sh and tune_peers.sh. peer_inputs BUILD_DIR PEERS_DIR, in the bench
# directory: the settled heap (cached by bench_dem_seed in heap.h5) as a LAMMPS data file, and the
# LIGGGHTS inputs from it, each made again when what it comes from is newer.
peer_inputs() {
  local build=$1 here=$2
  if [ ! -f heap.data ] || [ heap.h5 -nt heap.data ]; then
    THREADS=1 "$build/bench/bench_dem_seed" 40000 0 heap.data.tmp > /dev/null
    mv heap.data.tmp heap.data
  fi
  if [ ! -f heap_lig.data ] || [ ! -f roller.stl ] || [ heap.data -nt heap_lig.data ]; then
    /usr/bin/python3 "$here/make_liggghts_inputs.py" heap.data
  fi
}
