# A one-node Slurm cluster for a test, in a directory of its own: munged with its own key and
# socket, slurmctld and slurmd with their own slurm.conf (this machine's cores and memory, random
# ports, state and spool under the directory). start_slurm_cluster DIR exports SLURM_CONF and
# registers stop_slurm_cluster (by pid) on exit.
start_slurm_cluster() {
  local d=$1 host cpus mem port
  mkdir -p "$d/state" "$d/spool"
  host=$(hostname -s) cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ { print $2 }' /proc/meminfo) / 1024 - 1024 ))
  port=$(( 20000 + RANDOM % 20000 ))
  head -c 1024 /dev/urandom > "$d/munge.key" && chmod 400 "$d/munge.key"
  munged --force --key-file="$d/munge.key" --socket="$d/munge.sock" --pid-file="$d/munged.pid" \
    --log-file="$d/munged.log" --seed-file="$d/munged.seed" || return 1
  cat > "$d/slurm.conf" <<CONF
ClusterName=layerscope-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
AuthType=auth/munge
AuthInfo=socket=$d/munge.sock
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/slurmctld.pid
SlurmdPidFile=$d/slurmd.pid
SlurmctldLogFile=$d/slurmctld.log
SlurmdLogFile=$d/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF=$d/slurm.conf
  SLURM_TEST_DIR=$d
  trap 'stop_slurm_cluster; rm -rf "$work"' EXIT
  slurmctld -D -f "$SLURM_CONF" > "$d/slurmctld.out" 2>&1 &
  sleep 1
  slurmd -D -f "$SLURM_CONF" > "$d/slurmd.out" 2>&1 &
  for _ in $(seq 1 60); do
    sinfo -h -o %t 2>/dev/null | grep -qx idle && return 0
    sleep 0.5
  done
  cat "$d"/*.log >&2
  return 1
}

stop_slurm_cluster() {
  local d=$SLURM_TEST_DIR f pids=()
  for f in slurmd slurmctld munged; do
    [ -f "$d/$f.pid" ] && pids+=("$(cat "$d/$f.pid")")
  done
  [ ${#pids[@]} -gt 0 ] && kill "${pids[@]}" 2>/dev/null
  # The daemons, and the job steps slurmd started, end within seconds.
  for _ in $(seq 1 100); do
    local alive=0 p
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    pgrep -x slurmstepd >/dev/null && alive=1
    [ "$alive" -eq 0 ] && break
    sleep 0.1
  done
}
