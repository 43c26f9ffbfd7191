#!/usr/bin/env bash
# deploy/check-bundle.sh OUT [CMD...]: runs a deploy/bundle.sh folder as a host without our
# packages would, on this machine (root, Linux): in a private mount namespace whose
# /usr/lib/x86_64-linux-gnu holds only what bundle.sh leaves to the host (glibc, libstdc++,
# libgcc_s) and a Vulkan driver (this machine's lavapipe and its own libraries, as a GPU host has
# its driver's). First every bundled binary must resolve each library inside the bundle with no
# driver present; then CMD runs (default: a 64x64 Mandelbulb render with OUT/bin/gridleap).
set -euo pipefail
if [ $# -lt 1 ]; then
  echo "usage: deploy/check-bundle.sh OUT [CMD...]" >&2
  exit 2
fi
out=$(cd "$1" && pwd)
shift
sys=/usr/lib/x86_64-linux-gnu
host_libs="ld-linux-x86-64.so.2 libc.so.6 libm.so.6 libpthread.so.0 libdl.so.2 librt.so.1 libresolv.so.2
  libutil.so.1 libstdc++.so.6 libgcc_s.so.1"
driver=$sys/libvulkan_lvp.so

if [ "${GRIDLEAP_CHECK_INSIDE:-}" != 1 ]; then
  exec unshare --mount --propagation private env GRIDLEAP_CHECK_INSIDE=1 bash "$0" "$out" "$@"
fi

# Inside the namespace. The visible $sys: the host's libraries, plus what this script's own tools
# (bash, coreutils, grep, awk, mount) link; a bundled binary may resolve only host libraries there.
tools="bash sh cp ls grep awk mount umount mkdir rm cat env dirname timeout tr mktemp sort"
stage=$(mktemp -d)
mkdir -p "$stage/base" "$stage/driver"
for l in $host_libs; do cp -L "$sys/$l" "$stage/base/"; done
for t in $tools; do
  ldd "$(command -v "$t")" | awk '$2 == "=>" {print $3}' | while read -r p; do cp -Ln "$p" "$stage/base/" 2>/dev/null || true; done
done
# With the driver: lavapipe and what it links, where its ICD manifest names it.
cp -a "$stage/base/." "$stage/driver/"
cp -L "$driver" "$stage/driver/"
# Mesa's package also brings an implicit layer (device select), which the loader then loads.
cp -L "$sys"/libVkLayer_MESA_device_select.so "$stage/driver/" 2>/dev/null || true
ldd "$driver" | awk '$2 == "=>" {print $3}' | while read -r p; do cp -Ln "$p" "$stage/driver/" 2>/dev/null || true; done

mount --bind "$stage/base" "$sys"
echo "check-bundle: $sys holds $(ls "$sys" | wc -l) files: the host set and this script's tools' libraries"
status=0
for b in "$out"/libexec/*; do
  if ! list=$(LD_LIBRARY_PATH="$out/lib" "$sys/ld-linux-x86-64.so.2" --list "$b" 2>&1); then
    echo "check-bundle: $list" >&2
    status=1
    continue
  fi
  while read -r name arrow path _; do
    [ "$arrow" = "=>" ] || continue
    case " $(echo $host_libs) " in *" ${name##*/} "*) continue ;; esac
    case "$path" in
      "$out"/lib/*) ;;
      *) echo "check-bundle: $(basename "$b"): $name resolves to '$path', not inside the bundle" >&2; status=1 ;;
    esac
  done <<<"$list"
done
umount -l "$sys"
[ "$status" = 0 ] && echo "check-bundle: every bundled binary finds each library outside glibc/libstdc++/libgcc_s in the bundle"

mount --bind "$stage/driver" "$sys"
# Only that driver's manifest: the others name libraries no longer there, and the loader's
# complaints about them would reach the tests' validation messenger.
mkdir -p "$stage/icd.d"
cp /usr/share/vulkan/icd.d/lvp_icd.*.json "$stage/icd.d/"
mount --bind "$stage/icd.d" /usr/share/vulkan/icd.d
if [ $# -eq 0 ]; then
  set -- "$out/bin/gridleap" render 'procedural:mandelbulb?size=64' -o "$stage/check.png" --size 128x128 --engine vulkan
fi
echo "check-bundle: running $*"
rc=0
"$@" || rc=$?
umount -l /usr/share/vulkan/icd.d
umount -l "$sys"
rm -rf "$stage"
[ "$rc" = 0 ] || status=$rc
exit "$status"
