#!/usr/bin/env bash
# The timing series of README.md, interleaved deltasph / DualSPHysics so that the machine's noise
# hits both; one line per run (run.sh's) appended to ${LOG:-/tmp/dsph_runs/series.log}.
# The H/dx = 80 DualSPHysics run is the P1 run (MODE probe: a PART every 0.005 s); it is run on
# 1 thread: on this shared 2-core machine (other nice-0 builds running) DualSPHysics on 2 OpenMP
# threads was 2.5x slower than on 1 at H/dx = 40, and the 2-thread H/dx = 80 run (~1 h) was left out.
set -u
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
LOG="${LOG:-/tmp/dsph_runs/series.log}"
mkdir -p "$(dirname "$LOG")"
r() { "$here/run.sh" "$@" 2>&1 | grep -E '^(deltasph|dsph|P1)' | tee -a "$LOG"; }
r deltasph 40 1
r deltasph 40 2
r dsph 40 2
r deltasph 40 1
r dsph 40 1
r deltasph 40 2
r dsph 40 2
r deltasph 80 1
r dsph 80 1 probe
r deltasph 80 2
