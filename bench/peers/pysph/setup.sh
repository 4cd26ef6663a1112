#!/usr/bin/env bash
# Creates bench/peers/pysph/.venv with PySPH 1.0b2 (from PyPI) and pinned build/run-time deps.
#
# PySPH 1.0b2, compyle and cyarray ship only as sdists: they are compiled here with the system gcc
# (no build isolation, so the pinned Cython/numpy below are the ones used to build them). PySPH
# then compiles each application's kernels at run time (Cython -> C via compyle/mako, gcc), caching
# them in ~/.pysph/source.
#
# Usage: bench/peers/pysph/setup.sh            (idempotent: skips the work if the venv is complete)
#        FORCE=1 bench/peers/pysph/setup.sh    (rebuild the venv from scratch)
# Keeps the build to one core (MAKEFLAGS=-j1) unless MAKEFLAGS is set.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="$here/.venv"
PY="${PYTHON:-python3}"
export MAKEFLAGS="${MAKEFLAGS:--j1}"

# --- pinned versions (tried together on Python 3.11.7, gcc 12.2, Debian 12, 2026-12-12) ----------
# PySPH 1.0b2 (May 2025) needs numpy >= 2 at build time; numpy 2.2.6 and Cython 3.1.1 are the
# releases of that time and build it, compyle 0.9.1 and cyarray 1.2 without changes. (The newest
# served on 2026-12-12, numpy 2.4.6 + Cython 3.3.2, also build it and give bit-identical drop
# results; the older pair is kept as the pin.)
PINS=(
  "numpy==2.2.6"
  "Cython==3.1.1"
  "setuptools==80.9.0"
  "wheel==0.45.1"
  "mako==1.3.10"
  "pytools==2025.1.5"
  "Beaker==1.13.0"
  # transitive (of Mako, pytools), pinned too so that the venv is the same everywhere
  "MarkupSafe==3.0.4"
  "platformdirs==4.14.10"
  "siphash24==1.9"
  "typing_extensions==4.16.0"
)
SDISTS=(
  "cyarray==1.2"
  "compyle==0.9.1"
  "pysph==1.0b2"
)

if [[ -n "${FORCE:-}" ]]; then rm -rf "$venv"; fi
if [[ -x "$venv/bin/python" ]] && "$venv/bin/python" -c 'import pysph, compyle, cyarray' 2>/dev/null \
   && [[ "$("$venv/bin/python" -c 'import pysph; print(pysph.__version__)')" == "1.0b2" ]]; then
  echo "pysph venv ready: $venv"; exit 0
fi

"$PY" -m venv "$venv"
"$venv/bin/python" -m pip install -q --upgrade "pip==25.1.1"
"$venv/bin/python" -m pip install -q "${PINS[@]}"
# Build the sdists against the pinned Cython/numpy above, one at a time (pysph's setup.py cimports
# cyarray's .pxd files, so cyarray must be installed first); --no-deps keeps pip from upgrading pins;
# --no-cache-dir: pip's wheel cache would otherwise reuse a wheel built against other versions.
for s in "${SDISTS[@]}"; do
  echo "building $s (a few minutes for pysph) ..."
  "$venv/bin/python" -m pip install -q --no-cache-dir --no-build-isolation --no-deps "$s"
done
"$venv/bin/python" -m pip check
"$venv/bin/python" - <<'PY'
import pysph, compyle, cyarray, numpy, Cython
print("pysph", pysph.__version__, "compyle", compyle.__version__, "numpy", numpy.__version__,
      "Cython", Cython.__version__)
PY
echo "pysph venv ready: $venv"
