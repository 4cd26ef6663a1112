#!/usr/bin/env bash
# Runs the 2D dam break against a wall (Zhou et al. 1999) with one code at one resolution and
# thread count, and prints one line: code res threads wall_s steps particles.
#
# Usage: bench/peers/dualsphysics/run.sh CODE RES THREADS [MODE]
#   CODE    deltasph | dsph
#   RES     H/dx (40 -> 80x40 = 3200 fluid particles, 80 -> 12800)
#   THREADS OpenMP threads (dsph: -ompthreads:N) / worker threads (deltasph: --threads N)
#   MODE    time  (default): as little output as possible; the wall time of the solver alone
#           probe : DualSPHysics saves a PART every 0.005 s (t*sqrt(g/H) every 0.0202) and
#                   MeasureTool (under wine) interpolates the P1 pressure; writes
#                   $WORK/<run>/p1.csv (t_sqrt_g_over_H, p_P1 in rho0 g H). deltasph writes its
#                   probes.csv anyway, so MODE does not matter for it.
# Environment:
#   DSPH_ROOT   DualSPHysics tree built by setup.sh (default /work/dsph)
#   DELTASPH    deltasph binary (default /tmp/deltasph-new)
#   WORK        where run directories go (default /tmp/dsph_runs; nothing is written here)
#   DSPH_STEP   1 = Verlet (the example's choice), 2 = Symplectic (default 2)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
code="$1"; res="$2"; thr="$3"; mode="${4:-time}"
DSPH_ROOT="${DSPH_ROOT:-/work/dsph}"
DELTASPH="${DELTASPH:-/tmp/deltasph-new}"
WORK="${WORK:-/tmp/dsph_runs}"
STEP="${DSPH_STEP:-2}"
export WINEDEBUG=-all WINEPREFIX="${WINEPREFIX:-$DSPH_ROOT/wineprefix}"
WINE="${WINE:-/usr/lib/wine/wine64}"
mkdir -p "$WORK"

H=0.6; G=9.81

if [ "$code" = deltasph ]; then
  out="$WORK/deltasph_r${res}_t${thr}_$(date +%H%M%S)"
  TIMEFORMAT='%R %U %S'
  { time "$DELTASPH" run dam_break_wall --set resolution="$res" --set t_end=6 --threads "$thr" -q --out "$out" >"$out.log" 2>&1 ; } 2>"$out.time"
  python3 - "$out" "$res" "$thr" <<'EOF'
import json, sys
out, res, thr = sys.argv[1:]
real, user, sys_ = map(float, open(out + ".time").read().split())
load = " ".join(open("/proc/loadavg").read().split()[:3])
s = json.load(open(out + "/summary.json"))
def find(d, keys):
    if isinstance(d, dict):
        for k, v in d.items():
            if k in keys: return v
            r = find(v, keys)
            if r is not None: return r
    return None
print(f"deltasph res={res} threads={thr} wall_s={find(s, {'wall_s'})} "
      f"steps={find(s, {'steps'})} particles={find(s, {'particles', 'n_particles'})} "
      f"process_s={real:.2f} cpu_s={user+sys_:.2f} load={load} dir={out}")
EOF
  exit 0
fi

[ "$code" = dsph ] || { echo "CODE must be deltasph or dsph" >&2; exit 2; }
# geometry on the lattice: dp = H/res, boundary particles on the walls' lines x = 0, z = 0 and
# x = L with L = round(5.366 res) dp (GenCase puts every particle on one lattice)
read dp L LPLUS TMAX <<<"$(python3 -c "
H=$H; g=$G; r=$res
dp=H/r; n=round(5.366*r); L=n*dp
print(f'{dp:.10g} {L:.10g} {L+0.05:.10g} {6*(H/g)**0.5:.10g}')")"
if [ "$mode" = probe ]; then TOUT=0.005; else TOUT=100; fi
name="DamBreakWall2D_r${res}"
run="$WORK/dsph_r${res}_t${thr}_s${STEP}_${mode}_$(date +%H%M%S)"
mkdir -p "$run"
sed -e "s/@DP@/$dp/; s/@L@/$L/; s/@LPLUS@/$LPLUS/; s/@STEP@/$STEP/; s/@TMAX@/$TMAX/; s/@TOUT@/$TOUT/" \
  "$here/DamBreakWall2D_Def.template.xml" >"$run/${name}_Def.xml"
( cd "$run" && "$WINE" "$DSPH_ROOT/bin/windows/GenCase_win64.exe" "${name}_Def" "out/$name" -save:+all >gencase.log 2>&1 )
exe="$DSPH_ROOT/bin/linux/DualSPHysics5.4CPU_linux64"
TIMEFORMAT='%R %U %S'
{ time "$exe" -cpu -ompthreads:"$thr" "$run/out/$name" "$run/out" -svres:1 >"$run/dsph.log" 2>&1 ; } 2>"$run/time.txt"
read real user sys <"$run/time.txt"
val() { grep -m1 -F "$1" "$run/dsph.log" | sed 's/.*: *//'; }
echo "dsph res=$res threads=$thr step=$STEP wall_s=$real cpu_s=$(python3 -c "print(f'{$user+$sys:.2f}')") sim_runtime_s=$(val 'Simulation Runtime') steps=$(val 'Steps of simulation') particles=$(val 'Particles of simulation (initial)') excluded=$(val 'Excluded particles....') load=$(cut -d' ' -f1-3 /proc/loadavg) dir=$run"

if [ "$mode" = probe ]; then
  # P1 on the right wall (x = L) at z = 0.2667H: MeasureTool points at distances h, 1.5h (the
  # DualSPHysics examples' advice for DBC walls), 2h and 3h from the wall's boundary particles,
  # each at z = 0.2667H and +-0.015H (the 0.03H sensor of deltasph).
  h=$(python3 -c "print(2**0.5*$dp)")
  pts=$(python3 -c "
H=$H; L=$L; h=$h
zs=[0.2667*H-0.015*H, 0.2667*H, 0.2667*H+0.015*H]
print(','.join(f'pt={L-c*h:.6f}:0:{z:.6f}' for c in (1.0,1.5,2.0,3.0) for z in zs))")
  ( cd "$run" && "$WINE" "$DSPH_ROOT/bin/windows/MeasureTool_win64.exe" -dirdata out/data \
      -pointsdef:"$pts" -onlytype:-all,+fluid -vars:-all,+press,+kcorr -savecsv out/P1 >measuretool.log 2>&1 )
  python3 "$here/p1_from_measuretool.py" "$run/out" "$H" "$G" >"$run/p1.csv"
  echo "P1 csv: $run/p1.csv"
fi
