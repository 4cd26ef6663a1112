#!/usr/bin/env bash
# Peer benchmark: deltasph vs PySPH 1.0b2 on the oscillating drop (Antuono et al.; Monaghan &
# Rafiee 2013), same case, same resolution, same thread count, one period by default.
#
#   bench/compare.sh [RESOLUTION [THREADS]]        defaults: 100 1
#
# Environment:
#   PERIODS=1         simulated time in periods T = 4.827343 (both codes)
#   PYSPH_FRACTION=1  run PySPH for only this fraction of PERIODS and extrapolate its wall time
#                     (wall_s / fraction; its a(t) error then covers that fraction only)
#   REPEATS=2         number of rounds (runs are interleaved: deltasph, PySPH variants, again ...)
#   PYSPH_VARIANTS="rk4 rk4-frozen"
#                     PySPH set-ups, one row each: rk4 = the scheme's delta-SPH equations at every
#                     RK4 stage; rk4-frozen = delta term evaluated once per step and reused in
#                     stages 2-4 (drop.py --frozen-delta), which is what deltasph's RK4 does
#                     (docs/physics.md section 4); also tvdrk3, epec, pec (PySPH's own integrators)
#   OUT=DIR           where run directories, results.json and table.txt go (default: a new
#                     /tmp/deltasph-compare.XXXXXX)
#   DELTASPH=PATH     deltasph binary (default: target/release/deltasph if it exists, else it is
#                     built once with `cargo build --release`); copied into OUT and run from there
#   OMP_WAIT_POLICY   passed to PySPH when THREADS > 1 (default PASSIVE: with the default spin
#                     policy PySPH/OpenMP ran ~5x slower on a 2-core machine shared with other work)
#
# deltasph: `run oscillating_drop --out DIR --set resolution=N --set periods=P --threads T -q`,
# numbers from DIR/summary.json; its RK4 step does 4 RHS evaluations, so its particle-RHS
# evaluations per second = 4 x particle_steps_per_s.
# PySPH: bench/peers/pysph/drop.py (see its docstring: WCSPH scheme, delta-SPH, RK4 written on
# PySPH's integrator API, same dt rule as deltasph), single-threaded, --openmp when THREADS > 1.
# Compilation (cargo build, PySPH's run-time Cython/gcc) is never inside the timed wall_s.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
res="${1:-100}"
threads="${2:-1}"
periods="${PERIODS:-1}"
frac="${PYSPH_FRACTION:-1}"
read -r -a variants <<< "${PYSPH_VARIANTS:-rk4 rk4-frozen}"
repeats="${REPEATS:-2}"
out="${OUT:-$(mktemp -d /tmp/deltasph-compare.XXXXXX)}"
mkdir -p "$out"
export MAKEFLAGS="${MAKEFLAGS:--j1}"
PERIOD=4.827343008404139

pysph_dir="$root/bench/peers/pysph"
"$pysph_dir/setup.sh" >&2
py="$pysph_dir/.venv/bin/python"

if [[ -n "${DELTASPH:-}" ]]; then
  bin="$DELTASPH"
elif [[ -x "$root/target/release/deltasph" ]]; then
  bin="$root/target/release/deltasph"
else
  (cd "$root" && cargo build --release -q)
  bin="$root/target/release/deltasph"
fi
# A snapshot, so that a rebuild of target/release during the benchmark cannot mix two versions.
cp "$bin" "$out/deltasph.bin"
ds=("$out/deltasph.bin")

tf_pysph="$(python3 -c "print(repr($PERIOD*$periods*$frac))")"
omp_args=()
pysph_env=()
if (( threads > 1 )); then
  omp_args=(--openmp)
  pysph_env=(OMP_NUM_THREADS="$threads" OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}")
fi

variant_args() {  # PySPH command-line options of a variant
  case "$1" in
    rk4) echo "--integrator rk4" ;;
    rk4-frozen) echo "--integrator rk4 --frozen-delta" ;;
    tvdrk3|epec|pec) echo "--integrator $1" ;;
    *) echo "unknown PySPH variant: $1" >&2; exit 2 ;;
  esac
}
for v in "${variants[@]}"; do variant_args "$v" > /dev/null; done

# Compile PySPH's kernels for each variant once, untimed (cached in ~/.pysph).
echo "# PySPH: compiling kernels (first time only) ..." >&2
for v in "${variants[@]}"; do
  env "${pysph_env[@]}" "$py" "$pysph_dir/drop.py" --resolution 5 --tf 0.01 -q "${omp_args[@]}" \
    $(variant_args "$v") -d "$out/warmup_$v" > "$out/warmup_$v.log" 2>&1 \
    || { cat "$out/warmup_$v.log" >&2; exit 1; }
done

for ((k = 1; k <= repeats; k++)); do
  d="$out/deltasph_$k"
  echo "# [$k/$repeats] deltasph R/dx=$res threads=$threads periods=$periods ..." >&2
  (cd "$root" && "${ds[@]}" run oscillating_drop --out "$d" --set "resolution=$res" \
     --set "periods=$periods" --threads "$threads" -q) > "$out/deltasph_$k.log" 2>&1 \
     || { cat "$out/deltasph_$k.log" >&2; exit 1; }
  for v in "${variants[@]}"; do
    echo "# [$k/$repeats] pysph $v R/dx=$res threads=$threads t_end=$tf_pysph ..." >&2
    env "${pysph_env[@]}" "$py" "$pysph_dir/drop.py" --resolution "$res" --tf "$tf_pysph" -q \
       "${omp_args[@]}" $(variant_args "$v") -d "$out/pysph_${v}_$k" \
       > "$out/pysph_${v}_$k.log" 2>&1 || { tail -30 "$out/pysph_${v}_$k.log" >&2; exit 1; }
    grep '^{' "$out/pysph_${v}_$k.log" | tail -1 > "$out/pysph_${v}_$k.json"
  done
done

python3 - "$out" "$repeats" "$res" "$threads" "$periods" "$frac" "${variants[@]}" <<'PY' | tee "$out/table.txt"
import json, os, statistics, sys, datetime
out, repeats, res, threads = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
periods, frac, variants = float(sys.argv[5]), float(sys.argv[6]), sys.argv[7:]
ds, ps = [], {v: [] for v in variants}
for k in range(1, repeats + 1):
    s = json.load(open(os.path.join(out, 'deltasph_%d' % k, 'summary.json')))
    if s.get('status') != 'completed':
        sys.exit('deltasph run %d: %s %s' % (k, s.get('status'), s.get('message')))
    ds.append(dict(particles=s['particles'], steps=s['steps'], wall_s=s['wall_s'],
                   rhs=4*s['particle_steps_per_s'], err=s['a_error_max'],
                   version=s.get('version', '?'), threads=s.get('threads')))
    for v in variants:
        p = json.load(open(os.path.join(out, 'pysph_%s_%d.json' % (v, k))))
        if p.get('status') != 'completed':
            print('# WARNING: pysph %s run %d %s: %s' % (v, k, p.get('status'), p.get('message')))
        ps[v].append(dict(particles=p['particles'], steps=p['steps'], wall_s=p['wall_s']/frac,
                          rhs=p['rhs_evaluations_per_s'], err=p['a_error_max'],
                          version=p['pysph_version'], raw=p))
med = lambda rows, key: statistics.median(r[key] for r in rows)
cpu = next((l.split(':', 1)[1].strip() for l in open('/proc/cpuinfo')
            if l.startswith('model name')), '?')
pv = ps[variants[0]][0]['version']
print('# deltasph vs PySPH %s, oscillating drop, R/dx = %s, %s thread(s), %g period(s)%s'
      % (pv, res, threads, periods,
         '' if frac == 1 else ' (PySPH: %g of it, wall time extrapolated x%g)' % (frac, 1/frac)))
print('# %s UTC, %s, %d cores, load avg at end %s; deltasph %s; %d interleaved rounds; medians'
      % (datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M'), cpu,
         os.cpu_count(), open('/proc/loadavg').read().split()[0],
         ' + '.join(sorted(set(r['version'] for r in ds))), repeats))
print('# deltasph: RK4, 4 RHS/step, delta term frozen per step.  PySPH: WCSPH scheme, delta_sph,'
      ' cache_nnps=%s; a_err = max_t |a - a_exact|/R' % ps[variants[0]][0]['raw']['cache_nnps'])
fmt = '%-18s %9s %7s %9s %17s %14s %9s %10s %9s'
print(fmt % ('code', 'particles', 'steps', 'wall_s', 'runs wall_s', 'particle-RHS/s', 'a_err',
             'wall ratio', 'RHS ratio'))
def row(name, rows, ref):
    steps = rows[0]['steps']
    print(fmt % (name, rows[0]['particles'], steps if name == 'deltasph' or frac == 1
                 else '%d*' % steps, '%.2f' % med(rows, 'wall_s'),
                 ' '.join('%.1f' % r['wall_s'] for r in rows), '%.4g' % med(rows, 'rhs'),
                 '%.3g' % med(rows, 'err'),
                 '%.2fx' % (med(rows, 'wall_s')/med(ref, 'wall_s')),
                 '%.2fx' % (med(ref, 'rhs')/med(rows, 'rhs'))))
row('deltasph', ds, ds)
for v in variants:
    row('pysph ' + v, ps[v], ds)
print('# wall ratio = wall_s / deltasph wall_s; RHS ratio = deltasph particle-RHS/s / this one')
if frac != 1:
    print('# * PySPH steps are for %g of the run; its a_err covers that part only' % frac)
json.dump(dict(deltasph=ds, pysph=ps, resolution=res, threads=threads, periods=periods,
               pysph_fraction=frac), open(os.path.join(out, 'results.json'), 'w'), indent=1)
print('# raw: %s' % out)
PY
