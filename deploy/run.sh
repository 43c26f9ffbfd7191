#!/usr/bin/env bash
# One command: install what is missing, build in Release, fetch and import the demo data, and
# start the main job.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash deploy/install.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)"
bash deploy/demo-data.sh
bin=$root/build/release/server/cli/gridleap
for s in data/stores/*.glstore "procedural:mandelbulb?size=1024" "procedural:marschner-lobb?size=64"; do
  echo "== $s"
  "$bin" info "$s"
done
