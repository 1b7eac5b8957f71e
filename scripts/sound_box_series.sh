#!/usr/bin/env bash
# The box-size series of docs/analysis.md "Sound": per amplitude, steady bulk runs at
# L = 40, 100, 200 (c(k) per shell), paired +-5 % amplitude steps (gamma) and steady runs at
# rho (1 +- 10 %) (dP/drho), then `shaker analyze` and the table (python/sound_table.py).
#   scripts/sound_box_series.sh OUT_DIR [A3] [A2] [A1]      (default: A3 A2)
# Cost on 2 cores: A3 about 13 min (L = 200: 1.5e9 events), A2 about 3 min, A1 about 6 min.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
S="$root/build/drivers/shaker"
out="$1"; shift
amps=("$@"); [ ${#amps[@]} -gt 0 ] || amps=(A3 A2)
mkdir -p "$out"; cd "$out"
cat > base.toml <<'TOML'
# Base of the sound series: bulk steady state, rho = 0.5, S(k, omega) on.
[geometry]
kind = "bulk"
L = 40.0
[particles]
density = 0.5
[driving]
amplitude = 0.05
phase = "random"
[protocol]
equilibrate = 40.0
time = 300.0
sample_interval = 0.5
[observers]
dynamic_structure_factor = true
dynamic_interval = 0.15
dynamic_shells = 10
[run]
name = "sound"
output = "sound.h5"
seed = 1
TOML
steady() {  # name L amp time dt shells K eq   (two seeds of K realizations, merged)
  for seed in 1 2; do
    "$S" run base.toml --equilibrate "$8" --set geometry.L="$2" --amplitude "$3" --time "$4" \
      --set observers.dynamic_interval="$5" --set observers.dynamic_shells="$6" \
      --realizations "$7" --seed $seed --threads 2 -o "$1_s$seed.h5" --overwrite -q
  done
  "$S" merge "$1_s1.h5" "$1_s2.h5" -o "$1.h5" --overwrite
}
steps() {  # name amp eq time dt K   (one seed for both signs: common initial states)
  for q in up down; do
    f=$([ $q = up ] && echo 1.05 || echo 0.95)
    "$S" run base.toml --set observers.dynamic_structure_factor=false --amplitude "$2" \
      --quench-to "$(python3 -c "print($2 * $f)")" --equilibrate "$3" --time "$4" \
      --sample-interval "$5" --realizations "$6" --seed 7 --threads 2 -o "$1_$q.h5" --overwrite -q
  done
}
dens() {  # name amp L time K eq
  for r in 0.45 0.55; do
    "$S" run base.toml --set observers.dynamic_structure_factor=false --amplitude "$2" \
      --equilibrate "$6" --set geometry.L="$3" --density $r --time "$4" --realizations "$5" \
      --seed 9 --threads 2 -o "$1_rho$r.h5" --overwrite -q
  done
}
for a in "${amps[@]}"; do
  case $a in
    # amp, rho_k interval, times at L = 40/100/200 (>= 10 sound periods at k_min), equilibration
    A3) amp=0.05;  dt=0.15; t=(300 300 300);   eq=40;  step=(12 5 0.041);   dtime=200 ;;
    A2) amp=0.005; dt=1.4;  t=(300 600 1500);  eq=40;  step=(40 56 0.465);  dtime=400 ;;
    A1) amp=0.002; dt=2.5;  t=(600 1500 3000); eq=200; step=(200 144 1.2);  dtime=800 ;;
    *) echo "unknown amplitude $a (A1, A2, A3)" >&2; exit 2 ;;
  esac
  echo "sound_box_series: $a $(date +%T)" >&2
  steps "step$a" $amp "${step[0]}" "${step[1]}" "${step[2]}" 128
  dens "dens$a" $amp 100 $dtime 2 $eq
  # shells up to k = 0.5 (L = 40, 100) and 0.4 (L = 200); K = 2 x (4, 2, 3 at A3 / 2 otherwise)
  k200=$([ $a = A3 ] && echo 3 || echo 2)
  steady "${a}_L40" 40 $amp "${t[0]}" $dt 7 4 $eq
  steady "${a}_L100" 100 $amp "${t[1]}" $dt 27 2 $eq
  steady "${a}_L200" 200 $amp "${t[2]}" $dt 57 "$k200" $eq
  "$S" analyze ${a}_L40.h5 ${a}_L100.h5 ${a}_L200.h5 step${a}_up.h5 step${a}_down.h5 \
    dens${a}_rho0.45.h5 dens${a}_rho0.55.h5 > "analysis_$a.json"
  /usr/bin/python3 "$root/python/sound_table.py" "analysis_$a.json"
done
