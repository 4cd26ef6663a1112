#!/usr/bin/env bash
# Cost per particle-step vs N and parallel efficiency: the δ-SPH drop (RK4, CFL 2) at several
# resolutions, ~40 steps each, on 1 and 2 threads (or THREADS="1 2 4"), from summary.json.
#
#   bench/scaling.sh [RESOLUTIONS...]        default: 56 100 200 400 (10k, 31k, 126k, 503k particles)
#
# Prints: R/dx, particles, threads, steps, particle-steps/s, pair interactions/s,
# µs per particle-step, parallel efficiency vs 1 thread, heap bytes/particle and peak RSS
# bytes/particle (GNU time, if /usr/bin/time exists).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${DELTASPH:-$root/target/release/deltasph}"
[[ -x "$bin" ]] || (cd "$root" && cargo build --release -q)
read -r -a threads <<< "${THREADS:-1 2}"
res=("$@"); (( ${#res[@]} )) || res=(56 100 200 400)
out="$(mktemp -d /tmp/deltasph-scaling.XXXXXX)"
echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, $("$bin" --version)"
printf '%6s %10s %7s %6s %14s %14s %10s %8s %10s %10s\n' R/dx particles threads steps p-steps/s pairs/s us/p-step eff heap_B/p rss_B/p
for r in "${res[@]}"; do
  t_end=$(python3 -c "print(0.1 * 100 / $r)")
  base=""
  for t in "${threads[@]}"; do
    d="$out/r${r}_t${t}"
    rss_kb=""
    if [[ -x /usr/bin/time ]]; then
      /usr/bin/time -f '%M' -o "$d.rss" "$bin" run oscillating_drop --out "$d" \
        --set resolution="$r" --set t_end="$t_end" --threads "$t" -q
      rss_kb=$(tail -1 "$d.rss")
    else
      "$bin" run oscillating_drop --out "$d" --set resolution="$r" --set t_end="$t_end" --threads "$t" -q
    fi
    line=$(python3 - "$d/summary.json" "$t" "${base:-0}" "${rss_kb:-0}" <<'PY'
import json, sys
s = json.load(open(sys.argv[1])); t = int(sys.argv[2]); base = float(sys.argv[3]); rss = float(sys.argv[4])
ps = s["particle_steps_per_s"]
eff = ps / (t * base) if base > 0 else 1.0
rss_pp = rss * 1024 / s["particles"] if rss > 0 else float("nan")
print(f'{s["particles"]:10d} {t:7d} {s["steps"]:6d} {ps:14.4e} {s["pair_interactions_per_s"]:14.4e} '
      f'{1e6 / ps:10.3f} {eff:8.2f} {s["heap_bytes_per_particle"]:10.0f} {rss_pp:10.0f} {ps}')
PY
)
    ps=${line##* }
    [[ -z "$base" ]] && base=$ps
    printf '%6s %s\n' "$r" "${line% *}"
  done
done
echo "# raw: $out"
