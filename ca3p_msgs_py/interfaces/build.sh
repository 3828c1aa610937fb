#!/bin/sh
# Build the upstream interface packages the suite needs into a virtual environment:
#   sh ca3p_msgs_py/interfaces/build.sh VENV [BUILD_DIR]
# Each package here (tf2_msgs, nav2_msgs) is skipped when VENV's Python imports it already and,
# if an earlier run of this script installed it, its installed definitions equal these ones.
# Needs cmake, a C/C++ compiler, Python's headers and the rosidl/ament wheels of requirements.txt.
set -eu
HERE=$(cd "$(dirname "$0")" && pwd)
VENV=$(cd "$1" && pwd)
BUILD=${2:-build/interfaces}
PY="$VENV/bin/python3"
JOBS=${CMAKE_BUILD_PARALLEL_LEVEL:-$(nproc 2>/dev/null || echo 2)}

# package and the module:type its Python import is probed with
for entry in tf2_msgs:tf2_msgs.msg:TFMessage nav2_msgs:nav2_msgs.action:ComputePathToPose; do
  pkg=${entry%%:*}
  probe=${entry#*:}
  src="$HERE/$pkg"
  if "$PY" -c "from ${probe%%:*} import ${probe#*:}" 2>/dev/null; then
    current=yes
    if [ -d "$VENV/share/$pkg" ]; then
      for dir in msg srv action; do
        [ -d "$src/$dir" ] || continue
        for file in "$src/$dir"/*; do
          cmp -s "$file" "$VENV/share/$pkg/$dir/$(basename "$file")" || current=no
        done
      done
    fi
    if [ "$current" = yes ]; then
      echo "interfaces: $pkg importable already, not built"
      continue
    fi
  fi
  mkdir -p "$BUILD/$pkg"
  log="$BUILD/$pkg.log"
  start=$(date +%s)
  echo "interfaces: building $pkg into $VENV (log: $log)"
  if ! { cmake -S "$src" -B "$BUILD/$pkg" -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
           -DBUILD_TESTING=OFF -DPython3_EXECUTABLE="$PY" \
         && cmake --build "$BUILD/$pkg" --parallel "$JOBS" \
         && cmake --install "$BUILD/$pkg"; } >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    echo "interfaces: building $pkg failed (needs cmake, g++ and Python's headers; full log: $log)" >&2
    exit 1
  fi
  "$PY" -c "from ${probe%%:*} import ${probe#*:}"
  echo "interfaces: $pkg built in $(( $(date +%s) - start )) s"
done
