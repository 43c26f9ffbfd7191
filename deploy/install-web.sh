#!/usr/bin/env bash
# Installs what the web client's tests need, only what is missing: Debian's chromium (and node
# with npm), and playwright-core from npm into client/web/tests/node_modules.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
missing=()
command -v chromium >/dev/null 2>&1 || missing+=(chromium)
command -v node >/dev/null 2>&1 || missing+=(nodejs)
command -v npm >/dev/null 2>&1 || missing+=(npm)
if ((${#missing[@]})); then
  echo "deploy/install-web.sh: installing ${missing[*]}" >&2
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
cd "$root/client/web/tests"
if [ ! -f node_modules/playwright-core/package.json ]; then
  echo "deploy/install-web.sh: npm ci (playwright-core)" >&2
  # playwright-core drives the system chromium; it downloads no browser of its own.
  npm ci --no-audit --no-fund --loglevel=error || npm install --no-audit --no-fund --loglevel=error
fi
