#!/usr/bin/env bash
# The cluster build on a real Slurm (issue 19, item 4; README "Building a model from many scans on a
# cluster", docs/CLUSTER.md). Installs nothing: it names what is missing (tools/install-deps.sh --slurm).
#   1. a one-node Slurm on this machine, private to a temporary folder: its own munge key and munged
#      (socket, pid, log and seed files in the folder), slurm.conf written there (SLURM_CONF), slurmctld
#      and slurmd on ports of their own, no cgroups, no accounting; waits until sinfo shows the node idle
#   2. a small synthetic dataset (mm-synth) as scans/
#   3. the README's three job-array commands, taken from README.md itself and run as they stand (from the
#      folder holding scans/): the per-scan jobs as an array, the assembly as a job depending on it;
#      waits (squeue, no accounting database) until every job has left the queue, then checks that every
#      job COMPLETED with exit code 0, that every array task did its scan and that the assembly found
#      every direct match in the cache the tasks wrote
#   4. the single-machine build of the same scans (its own work folder, nothing reused) into local.h5
#   5. the two models equal in every number: h5diff (every dataset and every attribute; checked against
#      the files' own lists, and shown to notice a one-ulp change and a changed attribute), and cmp
# Both builds run with the same SOURCE_DATE_EPOCH (the model's provenance time) and the same relative
# command line (the provenance's input paths), so nothing in the file is excluded from the comparison.
# The daemons run as root (SlurmUser=root: one machine, one user; a real cluster runs them as a slurm
# user) and are shut down, the folder removed, on every exit (success, failure, Ctrl-C).
# Options (environment): BUILD_DIR (default build; configured and built when it has no CMakeCache.txt,
#   only mm-synth, mm-build and mm-inspect are built), JOBS (build parallelism, default: all cores),
#   TIMEOUT (seconds for the jobs, default 900), PORT (slurmctld's port, default 16817; slurmd takes
#   PORT+1), TMPDIR (where the temporary folder is made, default /tmp; slurmd runs the job scripts from
#   it, so it must allow executables), KEEP=1 (keep the temporary folder and print it; the daemons are
#   stopped all the same).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
build_dir=${BUILD_DIR:-build}
jobs=${JOBS:-$(nproc)}
timeout_s=${TIMEOUT:-900}
port=${PORT:-16817}
# The dataset: the scans the builder needs (the reference open-2, the closed mouth, the two teeth scans),
# a few mouth shapes for the later bootstrapping batches, and three identities.
only="expressions/open-2,expressions/closed,expressions/sil,expressions/aa,expressions/ou,expressions/smile"
only+=",expressions/teeth-upper,expressions/teeth-lower,identities/id-000,identities/id-001,identities/id-002"

start_s=$(date +%s)
step() { printf '\n== check-slurm [%d s]: %s\n' $(($(date +%s) - start_s)) "$*"; }
scratch=""
fail() {
  echo "check-slurm: $*" >&2
  if [ -n "$scratch" ] && [ -d "$scratch/run" ]; then
    # The logs of the jobs that did not complete; the assembly's when all did; every log when slurmctld
    # cannot say.
    local records logs=""
    if records=$(scontrol show job -o 2>/dev/null); then
      logs=$(grep -v 'JobState=COMPLETED' <<<"$records" | sed -n 's/.* StdOut=\([^ ]*\).*/\1/p' || true)
      [ -z "$logs" ] && [ -n "${assembly:-}" ] && logs="$scratch/run/slurm-$assembly.out"
    else
      logs=$(ls "$scratch"/run/slurm-*.out 2>/dev/null || true)
    fi
    for log in $logs; do
      [ -f "$log" ] || continue
      echo "---- $(basename "$log") (last 15 lines)" >&2
      tail -15 "$log" >&2
    done
  fi
  if [ -n "$scratch" ] && [ -d "$scratch/slurm/log" ]; then
    for log in "$scratch"/slurm/log/*.log "$scratch"/munge/munged.log; do
      [ -f "$log" ] || continue
      echo "---- $log (last 10 lines)" >&2
      tail -10 "$log" >&2
    done
  fi
  exit 1
}

# ---------------------------------------------------------------------------------------- what is needed
step "requirements"
missing=()
for c in munged:munge mungekey:munge munge:munge unmunge:munge slurmctld:slurmctld slurmd:slurmd \
  sinfo:slurm-client squeue:slurm-client sbatch:slurm-client scontrol:slurm-client scancel:slurm-client \
  h5diff:hdf5-tools h5ls:hdf5-tools h5dump:hdf5-tools h5cc:libhdf5-dev; do
  name=${c%%:*}
  package=${c#*:}
  command -v "$name" >/dev/null 2>&1 || missing+=("$name (Debian package $package)")
done
if [ ${#missing[@]} -gt 0 ]; then
  printf '  missing: %s\n' "${missing[@]}" >&2
  fail "Slurm, munge or the HDF5 tools are missing: install them with tools/install-deps.sh --slurm"
fi
# slurmd starts every job as its user and must run as root; here the daemons run as root (SlurmUser=root).
[ "$(id -u)" -eq 0 ] || fail "must run as root (slurmd runs the jobs as their users, which needs root)"
for p in "$port" $((port + 1)); do
  if (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
    fail "port $p on 127.0.0.1 is in use (another Slurm?); choose others with PORT=N (uses N and N+1)"
  fi
done
echo "  $(slurmctld -V), $(munged -V 2>&1 | head -1), $(h5diff --version)"

if [ ! -f "$build_dir/CMakeCache.txt" ]; then
  step "configure $build_dir (no tests, no benchmarks)"
  cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMM_BUILD_TESTS=OFF -DMM_BUILD_BENCH=OFF >/dev/null
fi
step "build mm-synth mm-build mm-inspect ($build_dir; nothing to do after a full build)"
mkdir -p "$build_dir"
cmake --build "$build_dir" -j "$jobs" --target mm-synth mm-build mm-inspect >"$build_dir/check-slurm-build.log" 2>&1 ||
  { tail -30 "$build_dir/check-slurm-build.log"; fail "the build of $build_dir failed"; }
bin=$(cd "$build_dir/bin" && pwd)

# ------------------------------------------------------------------------------- the private one-node Slurm
# munged insists on a socket folder everybody may enter (0755) and a key nobody else may read (0600).
scratch=$(mktemp -d "${TMPDIR:-/tmp}/reanimate-slurm.XXXXXX")
chmod 755 "$scratch"
mkdir -p "$scratch/munge" "$scratch/munge-run" "$scratch/slurm/state" "$scratch/slurm/spool" "$scratch/slurm/log" \
  "$scratch/run"
chmod 700 "$scratch/munge"
chmod 755 "$scratch/munge-run"
socket="$scratch/munge-run/munge.socket"

# Stops what this script started, by the pid files of the daemons it started: the jobs first (a slurmstepd
# outlives its slurmd), then slurmd, slurmctld and munged.
stop_pid() {  # PIDFILE NAME
  [ -f "$1" ] || return 0
  local pid
  pid=$(cat "$1")
  kill "$pid" 2>/dev/null || return 0
  for _ in $(seq 50); do
    kill -0 "$pid" 2>/dev/null || return 0
    sleep 0.2
  done
  echo "check-slurm: $2 (pid $pid) did not stop on SIGTERM; SIGKILL" >&2
  kill -9 "$pid" 2>/dev/null || true
}
cleanup() {
  local status=$?
  set +e
  if [ -f "$scratch/slurm/slurmctld.pid" ] && [ -n "$(squeue -h -o %A 2>/dev/null)" ]; then
    # shellcheck disable=SC2046  # job ids, one word each
    scancel $(squeue -h -o %A 2>/dev/null | sort -u) 2>/dev/null
    for _ in $(seq 50); do
      [ -z "$(squeue -h -o %A 2>/dev/null)" ] && break
      sleep 0.2
    done
  fi
  stop_pid "$scratch/slurm/slurmd.pid" slurmd &
  stop_pid "$scratch/slurm/slurmctld.pid" slurmctld &
  wait
  stop_pid "$scratch/munge-run/munged.pid" munged
  if [ "${KEEP:-0}" = 1 ]; then
    echo "check-slurm: daemons stopped; kept $scratch [$(($(date +%s) - start_s)) s]"
  else
    rm -rf "$scratch"
    echo "check-slurm: daemons stopped, $scratch removed [$(($(date +%s) - start_s)) s]"
  fi
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

step "munge: a key of its own, munged on $socket"
mungekey --create --keyfile="$scratch/munge/munge.key"
munged --socket="$socket" --key-file="$scratch/munge/munge.key" --pid-file="$scratch/munge-run/munged.pid" \
  --log-file="$scratch/munge/munged.log" --seed-file="$scratch/munge/munged.seed" ||
  fail "munged did not start"
munge -n -S "$socket" | unmunge -S "$socket" >"$scratch/munge/check.txt" 2>&1 ||
  { cat "$scratch/munge/check.txt" >&2; fail "a munge credential does not decode with the private munged"; }
grep '^STATUS' "$scratch/munge/check.txt" | sed 's/^/  /'

node=$(hostname -s)
cpus=$(nproc)
# Memory is not a scheduled resource here (CR_Core); the node announces 90% of what it has.
memory_mb=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
conf="$scratch/slurm/slurm.conf"
cat >"$conf" <<EOF
# One node on this machine, for tools/check-slurm.sh (written by it; removed on exit).
ClusterName=reanimate-check
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
# One machine, one user: the daemons run as root (a real cluster has a slurm user).
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$scratch/slurm/state
SlurmdSpoolDir=$scratch/slurm/spool
SlurmctldPidFile=$scratch/slurm/slurmctld.pid
SlurmdPidFile=$scratch/slurm/slurmd.pid
SlurmctldLogFile=$scratch/slurm/log/slurmctld.log
SlurmdLogFile=$scratch/slurm/log/slurmd.log
# No cgroups, no accounting: processes tracked through /proc, no task binding.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SwitchType=switch/none
MpiDefault=none
# One task per core: the array's tasks run side by side.
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
# The whole queue looked at every second (default 60): a core freed by a finished task is taken at once.
SchedulerParameters=sched_interval=1
ReturnToService=2
# Finished jobs stay visible to scontrol (no accounting database to ask) for an hour.
MinJobAge=3600
MailProg=/bin/true
NodeName=$node NodeHostname=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory_mb State=UNKNOWN
PartitionName=check Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
# Only this Slurm: no variables of an enclosing Slurm job.
while IFS= read -r v; do unset "$v"; done < <(compgen -e | grep '^SLURM_' || true)
export SLURM_CONF="$conf"

step "slurmctld and slurmd (node $node, $cpus CPUs, ${memory_mb} MB; ports $port and $((port + 1)))"
slurmctld || fail "slurmctld did not start"
slurmd || fail "slurmd did not start"
state=""
for _ in $(seq 60); do
  state=$(sinfo -h -n "$node" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 1
done
[ "$state" = idle ] || fail "the node $node is not idle after 60 s (sinfo says \"$state\")"
sinfo | sed 's/^/  /'

# ---------------------------------------------------------------------------------------------- the dataset
run="$scratch/run"
step "dataset: mm-synth, $(echo "$only" | tr ',' '\n' | wc -l) scans"
"$bin/mm-synth" --out "$run/scans" --no-previews --no-ground-truth --quiet --only "$only" | sed 's/^/  /'

# ------------------------------------------------------------------------------ the README's cluster commands
# The code block of the README's cluster section, as the user reads it.
block=$(awk '/^## Building a model from many scans on a cluster/ { s = 1; next }
  s && /^## / { exit }
  s && /^```/ { if (b) exit; b = 1; next }
  s && b { print }' README.md)
for expected in "--list-jobs" "sbatch --parsable --array" "--job \$SLURM_ARRAY_TASK_ID" "--dependency=afterok"; do
  [[ $block == *"$expected"* ]] || fail "README.md's cluster section has no command with \"$expected\""
done
printf '%s\n' "$block" >"$run/cluster.sh"
export PATH="$bin:$PATH"
# The model's provenance time (reproducible builds); the jobs inherit it with the rest of the environment.
SOURCE_DATE_EPOCH=$(git log -1 --format=%ct 2>/dev/null || echo 1700000000)
export SOURCE_DATE_EPOCH

step "the README's commands, from $run"
sed 's/^/  $ /' "$run/cluster.sh"
expected_jobs=$(cd "$run" && mm-build scans/ -o model.h5 --list-jobs)
t_submit=$(date +%s.%N)
(cd "$run" && bash -euo pipefail cluster.sh) >"$run/submit.log" 2>&1 ||
  { cat "$run/submit.log" >&2; fail "the README's commands failed"; }
sed 's/^/  /' "$run/submit.log"
assembly=$(sed -n 's/^Submitted batch job \([0-9][0-9]*\)$/\1/p' "$run/submit.log" | tail -1)
[ -n "$assembly" ] || fail "no \"Submitted batch job N\" line from the assembly's sbatch"

step "waiting for the jobs (at most $timeout_s s)"
last_print=0
while :; do
  queue=$(squeue -h -r -o '%i %T %r')
  [ -z "$queue" ] && break
  if grep -q 'DependencyNeverSatisfied' <<<"$queue"; then
    scontrol show job -o | grep -v 'JobState=COMPLETED' | cut -c1-200 >&2 || true
    fail "a per-scan job failed: the assembly waits for nothing (DependencyNeverSatisfied)"
  fi
  now=$(date +%s)
  if [ $((now - start_s)) -gt $((last_print + 10)) ]; then
    last_print=$((now - start_s))
    printf '  %3d s: %d running, %d pending\n' \
      "$(awk -v a="$t_submit" -v b="$(date +%s.%N)" 'BEGIN { printf "%d", b - a }')" \
      "$(grep -c ' RUNNING ' <<<"$queue" || true)" "$(grep -c ' PENDING ' <<<"$queue" || true)"
  fi
  if [ "$(awk -v a="$t_submit" -v b="$(date +%s.%N)" 'BEGIN { print (b - a > '"$timeout_s"') }')" = 1 ]; then
    squeue >&2
    fail "the jobs did not finish within $timeout_s s (TIMEOUT=N to wait longer)"
  fi
  sleep 1
done
t_done=$(date +%s.%N)

# Every job's record (kept for MinJobAge): state, exit code, array task, start and end.
scontrol show job -o >"$run/jobs.txt"
field() { sed -n "s/.* $1=\([^ ]*\).*/\1/p"; }
records=$(wc -l <"$run/jobs.txt")
tasks=$(grep -c ' ArrayTaskId=' "$run/jobs.txt" || true)
bad=$(grep -v 'JobState=COMPLETED .*ExitCode=0:0' "$run/jobs.txt" || true)
if [ -n "$bad" ]; then
  cut -c1-200 <<<"$bad" >&2
  fail "$(wc -l <<<"$bad") of $records jobs did not complete with exit code 0"
fi
[ "$tasks" = "$expected_jobs" ] || fail "the array ran $tasks tasks; mm-build --list-jobs says $expected_jobs"
[ "$records" = $((tasks + 1)) ] || fail "$records job records; expected $tasks array tasks and the assembly"
first_start=$(grep ' ArrayTaskId=' "$run/jobs.txt" | field StartTime | sort | head -1)
last_end=$(grep ' ArrayTaskId=' "$run/jobs.txt" | field EndTime | sort | tail -1)
array_s=$(($(date -d "$last_end" +%s) - $(date -d "$first_start" +%s)))
task_s=0
while IFS= read -r t; do
  IFS=: read -r h m s <<<"$t"
  task_s=$((task_s + 10#$h * 3600 + 10#$m * 60 + 10#$s))
done < <(grep ' ArrayTaskId=' "$run/jobs.txt" | field RunTime)
assembly_s=$(grep "^JobId=$assembly " "$run/jobs.txt" | field RunTime)
# Every task did its scan (its log says so), and the assembly found every direct match in the cache.
array=$(grep -m1 ' ArrayTaskId=' "$run/jobs.txt" | field ArrayJobId)
for k in $(seq 0 $((tasks - 1))); do
  log="$run/slurm-${array}_$k.out"
  if [ ! -f "$log" ] || ! grep -q "^mm-build: job $k of $tasks done" "$log"; then
    fail "array task $k's log (slurm-${array}_$k.out) does not say \"mm-build: job $k of $tasks done\""
  fi
done
[ -f "$run/model.h5" ] || fail "the assembly wrote no model.h5"
reused=$(sed -n 's/^scans matched: .*(\([0-9]*\) matches computed, \([0-9]*\) reused from the cache)$/\1 \2/p' \
  "$run/slurm-$assembly.out")
[ -n "$reused" ] || fail "the assembly's log (slurm-$assembly.out) has no \"scans matched\" line"
read -r assembly_computed assembly_reused <<<"$reused"
[ "$assembly_reused" = "$tasks" ] ||
  fail "the assembly reused $assembly_reused matches from the cache; the $tasks array tasks wrote $tasks"
printf '  %d array tasks (%d s of task time in %d s, first start to last end), all COMPLETED, exit 0\n' \
  "$tasks" "$task_s" "$array_s"
printf '  assembly job %s: %s, %s; %d direct matches from the tasks'"'"' cache, %d bootstrapped matches computed\n' \
  "$assembly" "$assembly_s" "$(grep -m1 '^peak memory:' "$run/slurm-$assembly.out")" "$assembly_reused" \
  "$assembly_computed"
cluster_wall=$(awk -v a="$t_submit" -v b="$t_done" 'BEGIN { printf "%.0f", b - a }')
echo "  submission to the last job's end: $cluster_wall s"

# ---------------------------------------------------------------------------------- the single-machine build
step "the single-machine build of the same scans: mm-build scans/ -o local.h5"
t0=$(date +%s.%N)
(cd "$run" && mm-build scans/ -o local.h5 >local.log 2>&1) ||
  { tail -20 "$run/local.log" >&2; fail "the local build failed"; }
t1=$(date +%s.%N)
local_line=$(grep '^scans matched:' "$run/local.log")
[[ $local_line == *" 0 reused from the cache)" ]] ||
  fail "the local build reused matches (\"$local_line\"): not independent"
printf '  %s; %.0f s\n' "$local_line" "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')"

# --------------------------------------------------------------------------------------------- the comparison
step "the two models, every number: h5diff -r model.h5 local.h5"
cd "$run"
"$bin/mm-inspect" model.h5 >inspect.txt 2>&1 || { cat inspect.txt >&2; fail "mm-inspect does not read model.h5"; }
awk '/^  [a-z]+:$/ { part = $1 } part == "shape:" && $1 == "vertices:" { v = $2 } $1 == "components:" { c[part] = $2 }
  $1 == "build_time:" { t = $2 } $1 == "git_commit:" { g = $2 }
  END { printf "  model.h5: %s vertices; components: shape %s, color %s, expression %s; build time %s, commit %s\n",
          v, c["shape:"], c["color:"], c["expression:"], t, g }' inspect.txt
set +e
h5diff -r model.h5 local.h5 >h5diff.txt 2>&1
diff_status=$?
set -e
if [ "$diff_status" -ne 0 ]; then
  grep -v '^0 differences found$' h5diff.txt | head -40 >&2
  fail "the cluster's model differs from the single-machine one (h5diff exit $diff_status)"
fi
if grep -qi 'not comparable' h5diff.txt; then
  grep -i 'not comparable' h5diff.txt >&2
  fail "h5diff found objects it cannot compare"
fi
# What h5diff compared, against the file's own lists: every dataset (h5ls) and every attribute (h5dump).
h5diff -v model.h5 local.h5 >h5diff-v.txt 2>&1 || true
datasets=$(h5ls -r model.h5 | grep -c ' Dataset ' || true)
attributes=$(h5dump -A model.h5 | grep -c '^ *ATTRIBUTE "' || true)
compared_d=$(grep -c '^dataset: ' h5diff-v.txt || true)
compared_a=$(grep -c '^attribute: ' h5diff-v.txt || true)
[ "$compared_d" = "$datasets" ] || fail "h5diff compared $compared_d datasets of $datasets"
[ "$compared_a" = "$attributes" ] || fail "h5diff compared $compared_a attributes of $attributes"
echo "  equal: h5diff compared all $datasets datasets and all $attributes attributes, 0 differences"
if cmp -s model.h5 local.h5; then
  echo "  cmp: the two files are identical byte for byte ($(stat -c %s model.h5) bytes)"
else
  echo "  cmp: the files' bytes differ (their contents do not: h5diff above)"
fi

# h5diff notices a change of one float by one ulp, and a changed attribute (a small HDF5 program changes a
# copy of the model).
cat >tamper.c <<'EOF'
/* tamper FILE OBJECT [ATTRIBUTE]: the dataset's first number one ulp up, or the string attribute's first
   character changed. */
#include <hdf5.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
int main(int argc, char** argv) {
  if (argc < 3) return 2;
  hid_t file = H5Fopen(argv[1], H5F_ACC_RDWR, H5P_DEFAULT);
  if (file < 0) return 1;
  if (argc == 3) {
    hid_t d = H5Dopen2(file, argv[2], H5P_DEFAULT), space = H5Dget_space(d);
    hssize_t n = H5Sget_simple_extent_npoints(space);
    double* v = malloc(sizeof(double) * (size_t)n);
    if (H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v) < 0) return 1;
    int single = H5Tget_size(H5Dget_type(d)) == 4;
    v[0] = single ? (double)nextafterf((float)v[0], INFINITY) : nextafter(v[0], INFINITY);
    if (H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v) < 0) return 1;
    H5Dclose(d);
  } else {
    hid_t object = H5Oopen(file, argv[2], H5P_DEFAULT);
    hid_t a = H5Aopen(object, argv[3], H5P_DEFAULT), type = H5Aget_type(a);
    char text[4096] = {0};
    if (H5Tget_size(type) >= sizeof(text) || H5Aread(a, type, text) < 0) return 1;
    text[0] = text[0] == 'X' ? 'Y' : 'X';
    if (H5Awrite(a, type, text) < 0) return 1;
    H5Aclose(a);
    H5Oclose(object);
  }
  return H5Fclose(file) < 0;
}
EOF
h5cc -o tamper tamper.c -lm >tamper-build.log 2>&1 ||
  { cat tamper-build.log >&2; fail "the HDF5 test program does not build (h5cc)"; }
number=$(h5ls -r model.h5 | awk '$2 == "Dataset" && $1 ~ /\/shape\/model\/mean$/ { print $1 }')
attribute_at=$(sed -n 's/^attribute: <\([^ ]*\) of <\([^>]*\)>>.*/\2 \1/p' h5diff-v.txt | head -1)
[ -n "$number" ] || fail "model.h5 has no /shape/model/mean"
[ -n "$attribute_at" ] || fail "h5diff -v listed no attribute of model.h5 to change"
cp model.h5 tampered-number.h5
cp model.h5 tampered-attribute.h5
./tamper tampered-number.h5 "$number" || fail "could not change $number in a copy"
# shellcheck disable=SC2086  # group and attribute name
./tamper tampered-attribute.h5 $attribute_at || fail "could not change the attribute $attribute_at in a copy"
for t in number attribute; do
  set +e
  h5diff model.h5 "tampered-$t.h5" >"h5diff-$t.txt" 2>&1
  s=$?
  set -e
  [ "$s" = 1 ] || fail "h5diff does not notice a changed $t (exit $s)"
  echo "  control: a copy with one $t changed: h5diff exit 1, \"$(paste -sd' ' "h5diff-$t.txt")\""
done
cd "$root"

printf '\ncheck-slurm: OK in %d s (%d array tasks; the cluster model equals the single-machine model)\n' \
  $(($(date +%s) - start_s)) "$tasks"
