#!/usr/bin/env bash
# Builds DualSPHysics v5.4 (CPU) from source on Linux and prepares GenCase/MeasureTool under wine.
#
# Usage: bench/peers/dualsphysics/setup.sh SRC [DEST]
#   SRC   either a checkout of github.com/DualSPHysics/DualSPHysics, or a bare git directory of
#         it (as the session's `fetch github:DualSPHysics/DualSPHysics` tool gives:
#         /work/.mirror/DualSPHysics+DualSPHysics/repo); tried with commit ef3721a861fd
#         (2025-04-16, "Update pre- and post-processing tools", v5.4.351 / GenCase v5.4.354.01)
#   DEST  where the tree is written and built (default /work/dsph); from a bare git dir only the
#         blobs present are written (that mirror lacks the big binaries, see README.md)
# Result: DEST/bin/linux/DualSPHysics5.4CPU_linux64, and a wine prefix DEST/wineprefix for
#         DEST/bin/windows/GenCase_win64.exe and MeasureTool_win64.exe.
# Needs root for apt-get (Debian 12: g++ 12.2, make, wine64 8.0, python3 with numpy).
set -euo pipefail
SRC="$1"; DEST="${2:-/work/dsph}"

if ! command -v g++ >/dev/null || ! command -v make >/dev/null || [ ! -x /usr/lib/wine/wine64 ]; then
  apt-get update
  DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends g++ make wine64
fi

mkdir -p "$DEST"
if [ -d "$SRC/src/source" ]; then
  [ "$(cd "$SRC" && pwd)" = "$(cd "$DEST" && pwd)" ] || cp -a "$SRC/." "$DEST/"
else
  # bare git dir: write every blob that is present (the mirror lacks bin/linux/GenCase_linux64,
  # MeasureTool_linux64, ..., and src/lib/linux_gcc/libChronoEngine.so)
  git --git-dir="$SRC" log -1 --format='building commit %H (%ad)'
  git --git-dir="$SRC" ls-tree -r HEAD | while read -r mode type sha path; do
    if git --git-dir="$SRC" cat-file -e "$sha" 2>/dev/null; then
      mkdir -p "$DEST/$(dirname "$path")"
      git --git-dir="$SRC" cat-file blob "$sha" >"$DEST/$path"
      [ "$mode" = 100755 ] && chmod +x "$DEST/$path"
    else
      echo "missing in the mirror: $path"
    fi
  done
fi

# CPU build. Chrono is off (src/lib/linux_gcc/libChronoEngine.so is absent in the mirror, and the
# dam break needs no Chrono), MoorDynPlus is off (not needed). Everything else as Makefile_cpu:
# g++ -O3 -fopenmp -ffast-math -std=c++0x, no -march=native.
cd "$DEST/src/source"
make -f Makefile_cpu -j"${JOBS:-2}" COMPILE_CHRONO=NO COMPILE_MOORDYNPLUS=NO
ls -l "$DEST/bin/linux/DualSPHysics5.4CPU_linux64"

# GenCase and the post-processing tools are closed source; the Linux binaries are not in the
# mirror, the Windows ones are: run them under wine (a fresh prefix, created on first use).
export WINEDEBUG=-all WINEPREFIX="$DEST/wineprefix"
/usr/lib/wine/wine64 "$DEST/bin/windows/GenCase_win64.exe" -ver 2>/dev/null | grep -m1 -i gencase || true
