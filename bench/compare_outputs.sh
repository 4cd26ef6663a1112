#!/usr/bin/env bash
# Do two deltasph binaries give the same outputs? Runs a set of small cases (the paper's drop
# with snapshots and checkpoints, the 2D impact, the 3D drop, a symplectic drop, the dam break
# against a wall, its standard-form, no-slip and viscous variants, the 3D dam break and impact,
# the compact list) with each binary and compares every file they write, byte for byte, except
# the ones that hold timings (summary.json is compared field by field without them, run.log and
# checkpoint.bin not at all) and config.toml (compared as a set of lines: a refactor may reorder
# the keys). Exit 0 when everything agrees. For a refactor (run it once more with
# DELTASPH_SIMD=baseline for the portable passes):
#   bench/compare_outputs.sh /path/to/old/deltasph target/release/deltasph
set -euo pipefail
old=${1:?usage: compare_outputs.sh OLD_BINARY NEW_BINARY}
new=${2:?usage: compare_outputs.sh OLD_BINARY NEW_BINARY}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
runs=(
  "drop oscillating_drop --set resolution=10 --set periods=0.5 --set snapshot_every=0.5 --set checkpoint_every=0.7"
  "dam dam_break_wall --set resolution=10 --set t_end=1.5 --set snapshot_every=0.4"
  "imp patch_impact --set resolution=12 --set t_end=0.5"
  "d3 oscillating_drop_3d --set resolution=6 --set t_end=0.5"
  "sym oscillating_drop --set resolution=10 --set periods=0.3 --set integrator=symplectic"
  "std oscillating_drop --set resolution=10 --set periods=0.3 --set scheme=standard"
  "alpha patch_impact --set resolution=12 --set t_end=0.3 --set scheme=alpha"
  "noslip dam_break_wall --set resolution=10 --set t_end=1 --set slip=no --set nu=0.002"
  "stdwall dam_break_wall --set resolution=10 --set t_end=1 --set scheme=standard"
  "db3 dam_break_3d --set resolution=8 --set t_end=0.5"
  "imp3 patch_impact_3d --set resolution=6 --set t_end=0.2 --set scheme=standard"
  "compact oscillating_drop --set resolution=10 --set periods=0.3 --set neighbour_list=compact"
)
status=0
for r in "${runs[@]}"; do
  read -r name args <<<"$r"
  for b in old new; do
    bin=$old
    [ "$b" = new ] && bin=$new
    # shellcheck disable=SC2086
    "$bin" run $args --out "$work/$b/$name" -q --threads 2 >/dev/null 2>&1 || echo "$b $name: exit $?"
  done
  (cd "$work/old/$name" && find . -type f | sort) >"$work/old.lst"
  (cd "$work/new/$name" && find . -type f | sort) >"$work/new.lst"
  if ! diff -q "$work/old.lst" "$work/new.lst" >/dev/null; then
    echo "$name: different files"; diff "$work/old.lst" "$work/new.lst" || true; status=1
  fi
  while read -r f; do
    case $f in
      */summary.json|*/run.log|*/checkpoint.bin) continue ;;
      */config.toml)
        cmp -s <(sort "$work/old/$name/$f") <(sort "$work/new/$name/$f") ||
          { echo "$name: $f differs (as a set of lines)"; status=1; } ;;
      *) cmp -s "$work/old/$name/$f" "$work/new/$name/$f" || { echo "$name: $f differs"; status=1; } ;;
    esac
  done <"$work/old.lst"
  python3 - "$work/old/$name/summary.json" "$work/new/$name/summary.json" "$name" <<'PY' || status=1
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
timing = {"wall_s", "particle_steps_per_s", "pair_interactions_per_s", "version", "heap_bytes_per_particle"}
bad = [k for k in set(a) | set(b) if k not in timing and a.get(k) != b.get(k)]
for k in bad:
    print(f"{sys.argv[3]}: summary.json `{k}`: {a.get(k)} vs {b.get(k)}")
sys.exit(1 if bad else 0)
PY
done
[ "$status" = 0 ] && echo "the same outputs: ${#runs[@]} runs"
exit "$status"
