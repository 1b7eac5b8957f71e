#!/usr/bin/env bash
# Side-by-side throughput of shaker's soft-sphere engine and LAMMPS on the same scene, state,
# stiffness, damping and time step (bulk L = 100 sigma, N = 5000, A = 0.05, omega = 50,
# e = 0.95, max overlap 0.01 at impact speed 12.5, dt = contact time / 50).
#
#   benchmarks/lammps/compare.sh [BUILD_DIR] [LAMMPS_STEPS]
#
# BUILD_DIR (default build-soft) must hold benchmarks/bench_soft (Release). Runs shaker
# (1 and 2 threads), LAMMPS (1 MPI rank, and 2 if mpirun is there), shaker again, and prints
# particle-steps per second (wall clock) and the ratio. Needs `lmp` (Debian: apt-get install
# lammps) and python3; without lmp only shaker's numbers are printed.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
build="${1:-$root/build-soft}"
steps="${2:-20000}"
bench="$build/benchmarks/bench_soft"
[[ -x "$bench" ]] || { echo "no $bench: build the bench_soft target first" >&2; exit 1; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

shaker_run() {  # $1 = label; prints "threads rate" lines
  SHAKER_BENCH_LAMMPS_DATA="$work/state.data" "$bench" --benchmark_filter='L:100/' \
    --benchmark_out="$work/$1.json" --benchmark_out_format=json >/dev/null 2>&1
  python3 - "$work/$1.json" <<'EOF'
import json, sys
for b in json.load(open(sys.argv[1]))["benchmarks"]:
    t = b["name"].split("threads:")[1].split("/")[0]
    print(t, b["particle_steps_per_s"])
EOF
}

lammps_run() {  # $1 = ranks; prints the rate
  local cmd=(lmp)
  if [[ "$1" -gt 1 ]]; then cmd=(mpirun --allow-run-as-root --oversubscribe -np "$1" lmp); fi
  (cd "$work" && "${cmd[@]}" -in "$here/in.bulk100" -var data state.data \
     -var vars state.data.in.vars -var steps "$steps" -log none -echo none) > "$work/lmp$1.out" 2>&1
  python3 - "$work/lmp$1.out" <<'EOF'
import re, sys
m = re.findall(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms",
               open(sys.argv[1]).read())
t, p, s, n = m[-1]
print(float(n) * float(s) / float(t))
EOF
}

echo "shaker bench_soft (L = 100, N = 5000), first pass"
out1="$(shaker_run first)"
echo "$out1" | while read -r t r; do printf '  shaker %s thread(s): %.3g particle-steps/s\n' "$t" "$r"; done
s1="$(echo "$out1" | awk '$1 == 1 {print $2}')"

if ! command -v lmp >/dev/null; then
  echo "lmp not found: install LAMMPS (apt-get install lammps) for the comparison"
  exit 0
fi
l1="$(lammps_run 1)"
printf '  LAMMPS 1 rank:  %.3g particle-steps/s\n' "$l1"
l2=""
if command -v mpirun >/dev/null; then
  l2="$(lammps_run 2 || true)"
  [[ -n "$l2" ]] && printf '  LAMMPS 2 ranks: %.3g particle-steps/s\n' "$l2"
fi
echo "shaker, second pass"
out2="$(shaker_run second)"
echo "$out2" | while read -r t r; do printf '  shaker %s thread(s): %.3g particle-steps/s\n' "$t" "$r"; done
s1b="$(echo "$out2" | awk '$1 == 1 {print $2}')"
s2b="$(echo "$out2" | awk '$1 == 2 {print $2}')"
python3 - "$s1" "$s1b" "$s2b" "$l1" "${l2:-0}" <<'EOF'
import sys
s1a, s1b, s2, l1, l2 = map(float, sys.argv[1:])
s1 = 0.5 * (s1a + s1b)
print(f"ratio shaker/LAMMPS, 1 thread vs 1 rank: {s1 / l1:.2f} (shaker mean of two passes {s1:.3g})")
if l2 > 0:
    print(f"ratio shaker/LAMMPS, 2 threads vs 2 ranks: {s2 / l2:.2f}")
EOF
