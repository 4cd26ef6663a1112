#!/usr/bin/env bash
# The gallery (docs/gallery.md): one run per case at a modest resolution, its last snapshot drawn
# by examples/snapshot.rs into docs/gallery/CASE.png (rewritten as a palette PNG by
# shrink_png.py), and a table row per case with the command and the run's wall time
# (summary.json's wall_s). Run from the repository root after
#   cargo build --release --bin deltasph --example snapshot
# Usage: docs/gallery/make.sh [RUNS_DIR] (default: a temporary directory; the runs are not kept).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=${DELTASPH_BIN:-target/release/deltasph}
SNAP=${SNAPSHOT_BIN:-target/release/examples/snapshot}
RUNS=${1:-$(mktemp -d)}
# (a snapshot interval longer than the run: the series holds the first and the last state)
S="--set snapshot_every=1000 -q"
row() { # case field args…
  local case=$1 field=$2
  shift 2
  local out="$RUNS/$case"
  "$BIN" run "$@" $S --force --out "$out"
  "$SNAP" "$out" --field "$field" --out "docs/gallery/$case.png" >/dev/null
  python3 docs/gallery/shrink_png.py "docs/gallery/$case.png"
  local wall
  wall=$(grep '"wall_s"' "$out/summary.json" | tr -dc '0-9.')
  local parts
  parts=$(grep '"particles"' "$out/summary.json" | tr -dc '0-9')
  printf '| %s | `deltasph run %s --set snapshot_every=1000` | %s | %.1f |\n' \
    "$case" "$*" "$parts" "$wall"
}
echo "| case | command | particles | wall s |"
echo "|---|---|---|---|"
row oscillating_drop speed oscillating_drop --set resolution=30 --set periods=0.25
row patch_impact pressure patch_impact --set resolution=40 --set t_end=0.3
row oscillating_drop_3d speed oscillating_drop_3d --set resolution=12 --set periods=0.25
row patch_impact_3d pressure patch_impact_3d --set resolution=12 --set t_end=0.3
row hydrostatic_tank pressure hydrostatic_tank --set resolution=20 --set t_end=2
row standing_wave speed standing_wave --set resolution=20 --set t_end=1
row dam_break pressure dam_break --set resolution=40
row dam_break_wall pressure dam_break_wall --set resolution=20 --set t_end=5.5
row dam_break_3d pressure dam_break_3d --set resolution=12 --set t_end=2
row couette speed couette --set resolution=20 --set t_end=1
row poiseuille speed poiseuille --set resolution=20 --set t_end=0.1
row wavemaker speed wavemaker --set resolution=10 --set t_end=20
row taylor_green speed taylor_green --set resolution=40 --set t_end=0.5
row lid_driven_cavity speed lid_driven_cavity --set resolution=30 --set t_end=5
row trapezoid pressure cases/trapezoid.toml --set t_end=2
