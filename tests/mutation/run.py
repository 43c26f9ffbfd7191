#!/usr/bin/env python3
"""Injects faults into the renderer one at a time and shows a named test failing for each.

Shader faults (cheap, the CI's `mutation_shaders` ctest): the raycast shader of the pool layout
(--layout: the texel buffer's by default, or the atlas's) is compiled from a mutated copy of
shaders/ with glslangValidator and test_render runs with GRIDLEAP_VK_SPV naming it
(server/render/pipeline_library.cpp), no rebuild.
Host faults (--host): the library holding the fault is built from a mutated copy of the tracked
tree under build/mutation/ (ccache hits every other file) and the build's test objects are
linked against it into a test_render of its own.

Each fault is exact search/replace on source text; a pattern that is not found (or found more
than once) is an error, so that a change to the source re-points the table below instead of
silently testing nothing. Before the faults, the unmutated shader must pass the same tests.

    tests/mutation/run.py [--build build/release] [--host] [--only NAME,...] [--layout buffer|atlas] [--list]
Exit 0 when every fault made its tests fail; 1 when one survived (or the baseline failed);
2 on bad use (a missing pattern, a tool that is not there).
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))

# name, kind, [(file, old, new), ...], gtest filter of the tests expected to fail, extra env.
FAULTS = [
    ("nearest filtering", "shader",
     [("shaders/raycast_buffer.comp", "  vec3 f = p - i0f;\n", "  vec3 f = step(0.5, p - i0f);\n"),
      ("shaders/raycast_buffer.comp", "  vec3 f = fract(p);\n", "  vec3 f = step(0.5, fract(p));\n")],
     "VulkanRenderer.FullResMatchesModel", {}),
    ("half-voxel shift", "shader",
     [("shaders/raycast_body.glsl", "vec3 c = clamp(uu * n - 0.5, vec3(0.0), n - 1.0);",
       "vec3 c = clamp(uu * n, vec3(0.0), n - 1.0);")],
     "VulkanRenderer.FullResMatchesModel", {}),
    ("a half-voxel shift of MIP's and MinIP's samples", "shader",
     [("shaders/raycast_body.glsl", "vec3 l_a = (ou + (t0 + jit * Delta) * du) * n - 0.5 - bo,",
       "vec3 l_a = (ou + (t0 + jit * Delta) * du) * n - bo,")],
     "VulkanModes.EachModeAgreesWithTheReference", {}),
    ("no opacity correction on coarse levels", "shader",
     [("shaders/raycast_body.glsl", "if (q < int(es)) keep *= keep;", "if (false) keep *= keep;")],
     "VulkanLod.OwnPyramidWhoseLevelsAreNotPowersOfTwoApart", {}),
    ("a fixed level 1", "shader",
     [("shaders/raycast_common.glsl", "    if (t >= fr.levels[q].lod.x) L = q;\n  return L;",
       "    if (t >= fr.levels[q].lod.x) L = q;\n  return min(1, int(LEVELS) - 1);")],
     "VulkanLod.OwnPyramidWhoseLevelsAreNotPowersOfTwoApart", {}),
    ("levels 2^L apart (the level choice before per-level steps)", "shader",
     [("shaders/raycast_common.glsl", "    if (t >= fr.levels[q].lod.x) L = q;\n  return L;",
       "    if (t >= fr.levels[1].lod.x * float(1 << (q - 1))) L = q;\n  return L;")],
     "VulkanLod.OwnPyramidWhoseLevelsAreNotPowersOfTwoApart", {}),
    ("early ray termination off", "shader",
     [("shaders/raycast_body.glsl", "if (tk >= t1 || acc.a >= ert || extreme_at_end(acc, mode)) {",
       "if (tk >= t1 || extreme_at_end(acc, mode)) {"),
      ("shaders/raycast_body.glsl", "          k += m;\n          if (acc.a >= ert) break;\n", "          k += m;\n")],
     "VulkanWork.WithNothingToLeapAWarmFrameTakesTheReferencesSamples", {}),
    ("MIP and MinIP rays ended before the TF's end", "shader",
     [("shaders/raycast_common.glsl", "(mode == MODE_MIP ? acc.r >= 1.0 : acc.r <= 0.0);",
       "(mode == MODE_MIP ? acc.r >= 0.9 : acc.r <= 0.1);")],
     "VulkanModes.MipRaysEndAtTheTfRangesEnd", {}),
    ("leaping off (empty cells sampled)", "shader",
     [("shaders/raycast_body.glsl", "          if (r != 0u) {\n", "          if (false) {\n")],
     "VulkanWork.LeapingSkipsMostOfTheReferencesSamples", {}),
    ("one hash probe", "shader",
     [("shaders/gridleap_shared.h", "GLP_CONST(uint, MAX_PROBES, 10u);", "GLP_CONST(uint, MAX_PROBES, 1u);")],
     "VulkanWork.EveryRequestIsKeptAndLoadedTheNextPass", {}),
    ("dropped requests (the pager loses half of a pass's requests)", "host",
     [("server/render/vulkan_pager.cpp", "  pager_->request(todo);\n",
       "  todo.resize(todo.size() / 2);\n  pager_->request(todo);\n")],
     "VulkanWork.EveryRequestIsKeptAndLoadedTheNextPass", {}),
    ("a pager that evicts a brick still in use", "host",
     [("server/render/brick_pool.cpp", "if (brick_[c] != kNoKey && !pins_[c] && last_use_[c] < protect_) {",
       "if (brick_[c] != kNoKey && !pins_[c]) {"),
      ("server/render/brick_pool.cpp", "if (brick_[s] != kNoKey && !pins_[s] && last_use_[s] < protect_from)",
       "if (brick_[s] != kNoKey && !pins_[s])")],
     "BrickPool.*:VulkanRenderer.SameImageWhateverBricksStrategyPoolAndHash", {}),
]
# Faults whose code differs per pool layout: the edits for the atlas shader (shaders/raycast.comp).
ATLAS_EDITS = {
    "nearest filtering": [("shaders/raycast.comp", "  vec3 q = floor(p * 256.0 + 0.5) * (1.0 / 256.0);\n",
                           "  vec3 q = floor(p + 0.5);\n")],
}
SHADER = {"buffer": "raycast_buffer.comp", "atlas": "raycast.comp"}


class Usage(Exception):
    pass


def mutate(tree, edits):
    for rel, old, new in edits:
        path = os.path.join(tree, rel)
        with open(path) as f:
            text = f.read()
        n = text.count(old)
        if n != 1:
            raise Usage(f"{rel}: pattern found {n} times, not once (re-point the fault): {old.strip()[:80]!r}")
        with open(path, "w") as f:
            f.write(text.replace(old, new))


def compile_shader(glslang, shaders, out, layout):
    cmd = [glslang, "--target-env", "vulkan1.2", f"-I{shaders}", f"-I{os.path.join(ROOT, 'server')}",
           "-o", out, os.path.join(shaders, SHADER[layout])]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise Usage("glslangValidator failed on the mutated shader:\n" + r.stdout + r.stderr)


def run_tests(binary, gfilter, env_extra, log, layout):
    env = dict(os.environ, GRIDLEAP_TEST_POOL_LAYOUT=layout, **env_extra)
    t = time.time()
    r = subprocess.run([binary, f"--gtest_filter={gfilter}", "--gtest_brief=1"], capture_output=True, text=True,
                       env=env)
    with open(log, "w") as f:
        f.write(r.stdout + r.stderr)
    # "[  FAILED  ] Suite.Test (12 ms)"; the summary line ("[  FAILED  ] 2 tests, listed below:") names none.
    failed = sorted({l[13:].split(" ")[0] for l in r.stdout.splitlines()
                     if l.startswith("[  FAILED  ] ") and "." in l[13:].split(" ")[0]})
    return r.returncode, failed, time.time() - t


def build_host_copy(name, edits, build, jobs):
    """Builds the library the fault is in from a mutated copy of the tracked tree, and links the
    build's own test objects against it: only the mutated file compiles (ccache hits the rest)."""
    libs = {rel.split("/")[1] for rel, _, _ in edits}
    if len(libs) != 1 or not all(rel.startswith("server/") for rel, _, _ in edits):
        raise Usage(f"{name}: a host fault edits files of one library under server/")
    lib = libs.pop()
    slug = "".join(c if c.isalnum() else "-" for c in name)[:40].strip("-")
    tree = os.path.join(ROOT, "build", "mutation", slug)
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout.split(b"\0")
    for rel in files:
        rel = rel.decode()
        src, dst = os.path.join(ROOT, rel), os.path.join(tree, rel)
        if not rel or not os.path.isfile(src):
            continue
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        shutil.copy2(src, dst)
    mutate(tree, edits)
    # Same layout as the worktree's (build/release two levels under the tree), so that ccache
    # (CCACHE_BASEDIR) hits on every file the fault does not touch.
    env = dict(os.environ)
    env.setdefault("CCACHE_DIR", "/work/ccache")
    env.setdefault("CCACHE_BASEDIR", os.path.dirname(ROOT))
    env.setdefault("CCACHE_NOHASHDIR", "1")
    subprocess.run(["cmake", "--preset", "release", "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache",
                    "-DCMAKE_C_COMPILER_LAUNCHER=ccache"], cwd=tree, env=env, check=True, capture_output=True)
    r = subprocess.run(["nice", "-n", "10", "cmake", "--build", "build/release", "--target", f"gridleap_{lib}",
                        f"-j{jobs}"], cwd=tree, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise Usage(f"the mutated copy does not build ({tree}):\n" + r.stdout[-3000:] + r.stderr[-3000:])
    # The build's link of test_render, with the mutated library and another output.
    cmds = subprocess.run(["ninja", "-C", build, "-t", "commands", "tests/test_render"], capture_output=True,
                          text=True, check=True).stdout.strip().splitlines()
    link = cmds[-1]
    if link.startswith(": && "):
        link = link[5:]
    link = link.split(" && ")[0]
    lib_rel = f"server/{lib}/libgridleap_{lib}.a"
    exe = os.path.join(tree, "test_render")
    if f" {lib_rel} " not in link or " -o tests/test_render " not in link:
        raise Usage(f"cannot find {lib_rel} and -o tests/test_render in the link of test_render")
    link = link.replace(f" {lib_rel} ", f" {os.path.join(tree, 'build', 'release', lib_rel)} ")
    link = link.replace(" -o tests/test_render ", f" -o {exe} ")
    subprocess.run(link, shell=True, cwd=build, check=True)
    return exe


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build", "release"), help="build tree with tests/test_render")
    ap.add_argument("--host", action="store_true", help="also the host faults (builds a mutated copy each)")
    ap.add_argument("--only", default="", help="comma-separated fault names (substrings)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--layout", choices=sorted(SHADER), default="buffer", help="pool layout the shader faults run on")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--verbose", action="store_true", help="print what the failing tests measured")
    a = ap.parse_args()
    faults = [f for f in FAULTS if a.host or f[1] == "shader"]
    if a.only:
        keys = [k.strip() for k in a.only.split(",") if k.strip()]
        faults = [f for f in FAULTS if any(k in f[0] for k in keys)]
    if a.list:
        for f in FAULTS:
            print(f"{f[1]:6}  {f[0]:62}  {f[3]}")
        return 0
    binary = os.path.join(os.path.abspath(a.build), "tests", "test_render")
    glslang = shutil.which("glslangValidator")
    if not os.path.isfile(binary):
        raise Usage(f"{binary}: no test_render (build it first)")
    if not glslang:
        raise Usage("glslangValidator: not on PATH")
    work = tempfile.mkdtemp(prefix="gridleap_mutation_")
    ok = True
    try:
        shader_faults = [f for f in faults if f[1] == "shader"]
        if shader_faults:
            # The baseline: the unmutated shader, loaded the same way, passes every named test.
            base = os.path.join(work, "baseline")
            shutil.copytree(os.path.join(ROOT, "shaders"), base)
            spv = os.path.join(work, "baseline.spv")
            compile_shader(glslang, base, spv, a.layout)
            gfilter = ":".join(sorted({f[3] for f in shader_faults}))
            env = {"GRIDLEAP_VK_SPV": spv}
            rc, failed, secs = run_tests(binary, gfilter, env, os.path.join(work, "baseline.log"), a.layout)
            print(f"baseline (unmutated shader): {'pass' if rc == 0 else 'FAIL ' + ' '.join(failed)} ({secs:.0f} s)",
                  flush=True)
            if rc != 0:
                print(open(os.path.join(work, "baseline.log")).read()[-4000:])
                return 1
        for i, (name, kind, edits, gfilter, env_extra) in enumerate(faults):
            if kind == "shader":
                tree = os.path.join(work, f"m{i}")
                shutil.copytree(os.path.join(ROOT, "shaders"), os.path.join(tree, "shaders"))
                mutate(tree, ATLAS_EDITS.get(name, edits) if a.layout == "atlas" else edits)
                spv = os.path.join(work, f"m{i}.spv")
                compile_shader(glslang, os.path.join(tree, "shaders"), spv, a.layout)
                env = dict(env_extra, GRIDLEAP_VK_SPV=spv)
                test_binary = binary
            else:
                test_binary = build_host_copy(name, edits, os.path.abspath(a.build), a.jobs)
                env = dict(env_extra)
            rc, failed, secs = run_tests(test_binary, gfilter, env, os.path.join(work, f"m{i}.log"), a.layout)
            caught = rc != 0 and bool(failed)
            ok = ok and caught
            print(f"{'caught' if caught else 'SURVIVED'}: {name} -> {' '.join(failed) if failed else 'no test failed'}"
                  f" ({secs:.0f} s)", flush=True)
            if a.verbose:
                with open(os.path.join(work, f"m{i}.log")) as f:
                    for line in f:
                        if "Failure" in line or line.startswith(("Expected", "  Actual", "Which is", "  actual")):
                            continue
                        if any(w in line for w in ("actual:", "dB", "samples", "agrees", "Value of")):
                            print("    " + line.rstrip())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except Usage as e:
        print(f"tests/mutation/run.py: {e}", file=sys.stderr)
        sys.exit(2)
