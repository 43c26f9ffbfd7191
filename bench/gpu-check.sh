#!/bin/sh
# bench/gpu-check.sh RESULTS_DIR: the checks for a GPU host, run from a deploy/bundle.sh folder
# (OUT/bench/gpu-check.sh), with nothing but /bin/sh and coreutils' timeout there. Under 10
# minutes in all: every step has its own timeout and the whole run a budget (GRIDLEAP_CHECK_BUDGET,
# default 570 s), and a step that runs out is recorded as such and the next one starts.
#
#   device        which Vulkan driver the loader picks (VK_LOADER_DEBUG=driver) and a tiny render
#   test_render   the renderer's tests (Vulkan and reference), --gtest_output=json
#   test_net      the server's Vulkan tests (ServerVulkanTest.*: real loopback sockets)
#   test_batch    the batch tests (sequences, resume and shards on the Vulkan engine)
#   peers         the gridleap half of bench/peers/run_peers.py: MNI T1, 1920x1080, step 0.5,
#                 a 6-frame rotation, 3 runs, each with its first image (for the PSNR at home)
#   overlap       3 cold renders of the MNI T1 at the peers' size with --stats (one process
#                 each): whether loading hides behind raycasting once the device raycasts
#   modes         2 turns of a DVR, an iso (80) and a MIP rotation of the MNI T1 at the peers'
#                 size (docs/benchmarks.md, the modes rows): the ratios of their warm frames
#   scale         the scale bench: procedural:mandelbulb?size=8192, 1080p, pool 512 MiB, cache
#                 1 GiB, one frame (docs/benchmarks.md), and the same at size=1024 for the ratio
#
# Writes RESULTS_DIR/NAME.json (gtest or bench JSON), NAME.log (stderr), summary.json (each
# step's exit status and seconds) and env.txt. GRIDLEAP_CHECK_QUICK=1 runs short settings (a
# CPU Vulkan like lavapipe, to test this script): fewer tests, small images and volumes.
set -u
here=$(cd "$(dirname "$0")/.." && pwd)
if [ $# -ne 1 ] || [ -z "$1" ]; then
  echo "usage: bench/gpu-check.sh RESULTS_DIR (run from a deploy/bundle.sh folder)" >&2
  exit 2
fi
if [ ! -x "$here/bin/gridleap" ] || [ ! -d "$here/data" ]; then
  echo "bench/gpu-check.sh: $here is not a deploy/bundle.sh folder (no bin/gridleap, data/)" >&2
  exit 2
fi
mkdir -p "$1" || exit 1
res=$(cd "$1" && pwd)
bin=$here/bin
quick=${GRIDLEAP_CHECK_QUICK:-0}
budget=${GRIDLEAP_CHECK_BUDGET:-570}
start=$(date +%s)
summary=""
failed=0

# step NAME CAP_SECONDS CMD...: runs CMD under min(CAP, what is left of the budget), stderr to
# NAME.log, stdout to NAME.json, or to NAME.log too when CMD wrote NAME.json itself (gtest).
step() {
  name=$1 cap=$2
  shift 2
  left=$((budget - ($(date +%s) - start)))
  t=$cap
  [ "$left" -lt "$t" ] && t=$left
  if [ "$t" -lt 5 ]; then
    echo "gpu-check: $name skipped: the ${budget} s budget is spent" >&2
    summary="$summary${summary:+,}
  {\"step\": \"$name\", \"status\": \"skipped\", \"seconds\": 0}"
    failed=1
    return
  fi
  echo "gpu-check: $name (at most $t s)" >&2
  t0=$(date +%s)
  rm -f "$res/$name.json"
  timeout --kill-after=10 "$t" "$@" >"$res/$name.out" 2>"$res/$name.log"
  rc=$?
  secs=$(($(date +%s) - t0))
  if [ -e "$res/$name.json" ]; then
    cat "$res/$name.out" >>"$res/$name.log"  # a test binary wrote its JSON itself; stdout is its log
    rm -f "$res/$name.out"
  elif [ -s "$res/$name.out" ]; then
    mv "$res/$name.out" "$res/$name.json"
  else
    rm -f "$res/$name.out"
  fi
  status=ok
  if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
    status=timeout
  elif [ "$rc" -ne 0 ]; then status=failed; fi
  [ "$status" = ok ] || failed=1
  echo "gpu-check: $name: $status (exit $rc, $secs s)" >&2
  summary="$summary${summary:+,}
  {\"step\": \"$name\", \"status\": \"$status\", \"exit\": $rc, \"seconds\": $secs, \"timeout_s\": $t}"
}

{
  echo "date: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
  echo "host: $(uname -a)"
  echo "cpus: $(nproc 2>/dev/null)"
  grep -m1 MemTotal /proc/meminfo
  command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L
  echo "vulkan drivers (ICD manifests):"
  ls /etc/vulkan/icd.d /usr/share/vulkan/icd.d /usr/local/share/vulkan/icd.d 2>/dev/null
  echo "--- bundle"
  cat "$here/BUILD_INFO"
} >"$res/env.txt" 2>&1

mni=$here/data/mni152_t1.glstore
if [ "$quick" = 1 ]; then
  render_filter='VulkanRenderer.FullResMatchesModel:VulkanFrame.BadParametersAreUsageErrors:VulkanSources.MarschnerLobbFloat32'
  net_filter='ServerVulkanTest.ColdFrameStreamsItsPassesThenConverges'
  batch_filter='BatchRun.VulkanShardsEqualOneRun'
  peers_size=320x180 peers_frames=2 peers_reps=1 modes_frames=2
  scale_size=320x180 scale_big=512 scale_small=128 scale_pool=64 scale_cache=256
else
  render_filter='*' net_filter='ServerVulkanTest.*' batch_filter='*'
  peers_size=1920x1080 peers_frames=6 peers_reps=3 modes_frames=4
  scale_size=1920x1080 scale_big=8192 scale_small=1024 scale_pool=512 scale_cache=1024
fi

# The loader names the driver it loads; a render of 64x64 proves the device works at all.
step device 60 env VK_LOADER_DEBUG=driver "$bin/gridleap" bench render \
  --source 'procedural:marschner-lobb?size=64' --size 64x64 --frames 1 --engine vulkan --preview 0

step test_render 180 "$bin/test_render" --gtest_filter="$render_filter" \
  --gtest_output="json:$res/test_render.json"
step test_net 90 "$bin/test_net" --gtest_filter="$net_filter" --gtest_output="json:$res/test_net.json"
step test_batch 90 "$bin/test_batch" --gtest_filter="$batch_filter" --gtest_output="json:$res/test_batch.json"

rep=0
while [ "$rep" -lt "$peers_reps" ]; do
  step "peers-gridleap-$rep" 60 "$bin/gridleap" bench render --source "$mni" --size "$peers_size" \
    --engine vulkan --frames "$peers_frames" --scenario rotation --step 0.5 --preview 8 --pool-mb 64 \
    --first-image "$res/peers-gridleap-$rep.png"
  rep=$((rep + 1))
done

rep=0
while [ "$rep" -lt 3 ]; do
  step "overlap-$rep" 60 "$bin/gridleap" render "$mni" -o "$res/overlap-$rep.png" --size "$peers_size" \
    --stats "$res/overlap-$rep.json"
  rep=$((rep + 1))
done

# The modes rows' settings, DVR, iso and MIP in turn, so that a drift of the host's speed reaches
# each mode alike.
rep=0
while [ "$rep" -lt 2 ]; do
  for m in dvr iso mip; do
    iso=""
    [ "$m" = iso ] && iso="--iso 80"
    # shellcheck disable=SC2086 # $iso is no word or two words
    step "modes-$m-$rep" 30 "$bin/gridleap" bench render --source "$mni" --size "$peers_size" --engine vulkan \
      --frames "$modes_frames" --scenario rotation --step 0.5 --preview 8 --pool-mb 64 --mode "$m" $iso
  done
  rep=$((rep + 1))
done

step scale-$scale_big 240 "$bin/gridleap" bench render --source "procedural:mandelbulb?size=$scale_big" \
  --size "$scale_size" --pool-mb "$scale_pool" --cache-mb "$scale_cache" --frames 1 --scenario rotation \
  --engine vulkan --per-pass --final-only
step scale-$scale_small 120 "$bin/gridleap" bench render --source "procedural:mandelbulb?size=$scale_small" \
  --size "$scale_size" --pool-mb "$scale_pool" --cache-mb "$scale_cache" --frames 1 --scenario rotation \
  --engine vulkan --per-pass --final-only

total=$(($(date +%s) - start))
printf '{"bench": "gpu-check", "quick": %s, "budget_s": %s, "total_s": %s, "steps": [%s\n]}\n' \
  "$([ "$quick" = 1 ] && echo true || echo false)" "$budget" "$total" "$summary" >"$res/summary.json"
echo "gpu-check: $total s in all; results in $res (summary.json)" >&2
exit $failed
