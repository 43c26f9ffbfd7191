#!/usr/bin/env bash
# One command: install what is missing, build in Release, fetch and import the demo data, and
# start the main job: the render server on the demo data (stores in data/stores plus the
# procedural sources). GRIDLEAP_LISTEN overrides the address (default 127.0.0.1:8080).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
bash deploy/install.sh
cmake --preset release >/dev/null
cmake --build --preset release -j"$(nproc)" --target gridleap
bash deploy/demo-data.sh
bin=$root/build/release/server/cli/gridleap
for s in data/stores/*.glstore; do
  echo "== $s: $("$bin" info "$s" | tr -d ' \n' | cut -c1-160)..."
done
listen=${GRIDLEAP_LISTEN:-127.0.0.1:8080}
echo "gridleap: open http://$listen/ in a browser (Ctrl-C stops the server)"
exec "$bin" serve --data "$root/data/stores" --listen "$listen" "$@"
