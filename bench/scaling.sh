#!/usr/bin/env bash
# Cost per particle-step vs N and parallel efficiency: the δ-SPH drop (RK4, CFL 2) at several
# resolutions, ~40 steps each, on 1 and 2 threads (or THREADS="1 2 4"), from summary.json.
#
#   bench/scaling.sh [RESOLUTIONS...]        default: 56 100 200 400 (10k, 31k, 126k, 503k particles)
#
# Environment: REPEATS=3 sweeps, run one after another (interleaved: every resolution and thread
# count once per sweep); each row is the fastest of its runs, and the efficiency is computed from
# the fastest rows (single runs of 0.3–2 s vary by ±30% on a shared machine). THREADS, DELTASPH
# (the binary; default target/release/deltasph, built if missing).
#
# Prints: R/dx, particles, threads, steps, particle-steps/s, pair interactions/s,
# µs per particle-step, parallel efficiency vs the first thread count, heap bytes/particle and
# peak RSS bytes/particle (GNU time, if /usr/bin/time exists; the largest of the runs), and the
# spread of particle-steps/s over the runs.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="${DELTASPH:-$root/target/release/deltasph}"
[[ -x "$bin" ]] || (cd "$root" && cargo build --release -q)
read -r -a threads <<< "${THREADS:-1 2}"
repeats="${REPEATS:-3}"
res=("$@"); (( ${#res[@]} )) || res=(56 100 200 400)
out="$(mktemp -d /tmp/deltasph-scaling.XXXXXX)"
echo "# $(date -u '+%Y-%m-%d %H:%M UTC'), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) cores, $("$bin" --version), best of $repeats"
for k in $(seq "$repeats"); do
  for r in "${res[@]}"; do
    t_end=$(python3 -c "print(0.1 * 100 / $r)")
    for t in "${threads[@]}"; do
      d="$out/r${r}_t${t}_$k"
      if [[ -x /usr/bin/time ]]; then
        /usr/bin/time -f '%M' -o "$d.rss" "$bin" run oscillating_drop --out "$d" \
          --set resolution="$r" --set t_end="$t_end" --threads "$t" -q
      else
        "$bin" run oscillating_drop --out "$d" --set resolution="$r" --set t_end="$t_end" --threads "$t" -q
      fi
    done
  done
done
python3 - "$out" "$repeats" "${res[*]}" "${threads[*]}" <<'PY'
import json, math, os, sys
out, repeats = sys.argv[1], int(sys.argv[2])
res, threads = sys.argv[3].split(), [int(t) for t in sys.argv[4].split()]
print(f'{"R/dx":>6} {"particles":>10} {"threads":>7} {"steps":>6} {"p-steps/s":>14} {"pairs/s":>14} '
      f'{"us/p-step":>10} {"eff":>8} {"heap_B/p":>10} {"rss_B/p":>10} {"spread":>8}')
for r in res:
    base = None
    for t in threads:
        runs = []
        for k in range(1, repeats + 1):
            d = os.path.join(out, f"r{r}_t{t}_{k}")
            s = json.load(open(os.path.join(d, "summary.json")))
            rss = float(open(d + ".rss").read().split()[-1]) if os.path.exists(d + ".rss") else math.nan
            runs.append((s, rss))
        best, _ = max(runs, key=lambda x: x[0]["particle_steps_per_s"])
        ps = best["particle_steps_per_s"]
        base = base or (ps, t)
        eff = ps * base[1] / (t * base[0])
        n = best["particles"]
        rss_pp = max(x[1] for x in runs) * 1024 / n
        slow = min(x[0]["particle_steps_per_s"] for x in runs)
        print(f'{r:>6} {n:10d} {t:7d} {best["steps"]:6d} {ps:14.4e} {best["pair_interactions_per_s"]:14.4e} '
              f'{1e6 / ps:10.3f} {eff:8.2f} {best["heap_bytes_per_particle"]:10.0f} {rss_pp:10.0f} '
              f'{ps / slow - 1:7.0%}')
PY
echo "# raw: $out"
