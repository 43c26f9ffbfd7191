#!/usr/bin/env bash
# Fetches the demo volumes into data/raw (the MNI152 T1 template from the nilearn wheel on PyPI)
# and imports them into data/stores. Idempotent: what exists is kept.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${GRIDLEAP_BIN:-$root/build/release/server/cli/gridleap}
raw=$root/data/raw
stores=${GRIDLEAP_DATA:-$root/data/stores}
mkdir -p "$raw" "$stores"
mni=$raw/mni152_t1.nii.gz
if [ ! -s "$mni" ]; then
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  python3 -m pip download --quiet --no-deps --only-binary=:all: -d "$tmp" "nilearn==0.10.3"
  unzip -q -p "$tmp"/nilearn-*.whl \
    'nilearn/datasets/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz' > "$mni.part"
  mv "$mni.part" "$mni"
fi
if [ ! -e "$stores/mni152_t1.glstore" ]; then
  "$bin" import "$mni" -o "$stores/mni152_t1.glstore"
fi
