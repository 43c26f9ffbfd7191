// Faults injected into whole commands: `gridleap import` killed with SIGKILL at random moments
// (the store's name never shows a half-written store; the next import removes what a killed one
// left), and a disk that fills up during import and batch (one line naming the file, exit status
// 1, nothing partial left on the disk).
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <thread>

#include "../store/test_formats.h"
#include "cli_test_util.h"
#include "image/encode.h"

namespace fs = std::filesystem;
using namespace testfmt;
using gltest::run_gridleap;
using gridleap::DType;

namespace {

std::set<std::string> names_in(const std::string& dir) {
  std::set<std::string> s;
  for (auto& e : fs::directory_iterator(dir)) s.insert(e.path().filename().string());
  return s;
}

std::string sh_quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

void expect_one_line(const std::string& err, const std::string& command) {
  ASSERT_FALSE(err.empty());
  EXPECT_EQ(err.find('\n'), err.size() - 1) << "not one line: " << err;
  EXPECT_EQ(err.rfind("gridleap " + command + ": ", 0), 0u) << err;
}

// Runs `command` (sh) with a fresh tmpfs of `kib` KiB at `mnt`, in a mount namespace of its own
// (as root directly, otherwise as root of a new user namespace), so nothing is left mounted
// whatever happens. What the command left on that disk is copied to `keep` before it goes.
// Returns the command's status, or -1 where no tmpfs can be mounted here.
int run_on_small_disk(const std::string& mnt, int kib, const std::string& command, const std::string& keep) {
  fs::create_directories(mnt);
  fs::create_directories(keep);
  std::string inner = "mount -t tmpfs -o size=" + std::to_string(kib) + "k gridleap-test " + sh_quoted(mnt) +
                      " || exit 99; " + command + "; rc=$?; cp -a " + sh_quoted(mnt + "/.") + " " + sh_quoted(keep) +
                      "; exit $rc";
  std::string shell = std::string("unshare ") + (::geteuid() == 0 ? "" : "--user --map-root-user ") +
                      "--mount sh -c " + sh_quoted(inner) + " 2>/dev/null";
  int st = std::system(shell.c_str());
  int rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return rc == 99 ? -1 : rc;
}

// A whole file in one read (the stores here are megabytes, which a byte iterator crawls through
// in a sanitizer build).
std::vector<char> file_bytes(const std::string& p) {
  std::ifstream f(p, std::ios::binary | std::ios::ate);
  std::vector<char> b(f ? size_t(f.tellg()) : 0);
  f.seekg(0);
  f.read(b.data(), std::streamsize(b.size()));
  return b;
}

bool has_partial(const std::string& dir) {
  for (auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".partial") return true;
  return false;
}

// True while `pid` has not exited (its exit status is left for wait_status).
bool still_running(pid_t pid) {
  siginfo_t info{};
  return ::waitid(P_PID, id_t(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 && info.si_pid == 0;
}

bool has_partial_of(const std::string& dir, pid_t pid) {
  for (auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find("." + std::to_string(pid) + ".partial") != std::string::npos) return true;
  return false;
}

std::string read_text(const std::string& p) {
  std::ifstream f(p);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

}  // namespace

// Kills at random moments of an import: two during start-up (before its temporary appears, as
// timed on an uninterrupted import), then kills while it writes until eight have landed there (a
// moment drawn over the uninterrupted import's writing time, first its first 80 %, counted from
// when this run's temporary appears, as start-up times vary much on a busy machine). A kill that
// comes after the import ended shrinks the window for the next ones: on a busy machine later
// imports often write faster than the timed one. After each, the store's name holds the whole
// store (byte for byte the uninterrupted one) or nothing, and besides it at most the killed run's
// temporary: each run removes the one the run before it left.
TEST(ImportKilled, NoStoreIsEverHalfWrittenAndTheNextRunCleansUp) {
  TempDir d;
  std::string raw = d / "v.raw";
  write_raw(raw, make_volume({128, 128, 128}, DType::U16, 7));
  std::string out_dir = d / "out";
  fs::create_directories(out_dir);
  std::string store = out_dir + "/v.glstore";
  std::vector<std::string> args = {"import", raw,   "--dims", "128,128,128", "--dtype", "uint16", "--brick",
                                   "16",     "-q",  "--threads", "2",        "-o",      store};
  // The uninterrupted import, watched: when its temporary appears, when it ends.
  auto t0 = std::chrono::steady_clock::now();
  pid_t pid = gltest::spawn_gridleap(args, d / "stdout.txt", d / "stderr.txt");
  ASSERT_GT(pid, 0);
  double created_s = -1;
  int status = -1;
  for (;;) {
    if (created_s < 0 && has_partial(out_dir))
      created_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    int st = 0;
    if (::waitpid(pid, &st, WNOHANG) == pid) {
      status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
      break;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  double whole_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(status, 0) << read_text(d / "stderr.txt");
  if (created_s < 0) created_s = 0;  // written faster than polled
  auto want = file_bytes(store);
  ASSERT_EQ(gltest::run_gridleap(d.path(), args).status, 0);
  ASSERT_TRUE(file_bytes(store) == want) << "two imports of one volume differ: the comparison below cannot work";

  std::random_device rd;
  unsigned seed = rd();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> startup(0.0, created_s), unit(0.0, 1.0);
  double window_s = 0.8 * (whole_s - created_s);
  const int kStartupKills = 2, kWantMidWrite = 8, kMaxKills = 30;
  int kills = 0, mid_import = 0, mid_write = 0;
  for (int i = 0; i < kMaxKills && (i < kStartupKills || mid_write < kWantMidWrite); ++i) {
    fs::remove(store);
    bool during_startup = i < kStartupKills;
    double at = during_startup ? startup(rng) : window_s * unit(rng);
    pid = gltest::spawn_gridleap(args, d / "stdout.txt", d / "stderr.txt");
    ASSERT_GT(pid, 0);
    while (!during_startup && !has_partial_of(out_dir, pid) && still_running(pid))
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    std::this_thread::sleep_for(std::chrono::duration<double>(at));
    ::kill(pid, SIGKILL);
    status = gltest::wait_status(pid);
    bool killed = status == 128 + SIGKILL;
    ++kills;
    mid_import += killed;
    if (!killed && !during_startup) window_s = 0.7 * at;
    SCOPED_TRACE("kill " + std::to_string(i) + " " + std::to_string(at) + " s " +
                 (during_startup ? "after the start" : "after the temporary appeared"));
    if (fs::exists(store)) EXPECT_TRUE(file_bytes(store) == want) << "a store that is not the whole store";
    else EXPECT_TRUE(killed) << "exited " << status << " without a store: " << read_text(d / "stderr.txt");
    auto left = names_in(out_dir);
    left.erase("v.glstore");
    EXPECT_LE(left.size(), killed ? 1u : 0u) << "temporaries of earlier runs are left: " << *left.begin();
    mid_write += !during_startup && (!left.empty() || (killed && fs::exists(store)));  // writing, or between rename and exit
  }
  std::printf("whole import %.2f s (temporary after %.2f s); of %d kills %d landed before the import ended, %d "
              "once the store was being written\n", whole_s, created_s, kills, mid_import, mid_write);
  EXPECT_GE(mid_write, kWantMidWrite) << "too few kills landed while the store was being written";
  gltest::Run again = run_gridleap(d.path(), args);
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_TRUE(file_bytes(store) == want);
  EXPECT_EQ(names_in(out_dir), std::set<std::string>{"v.glstore"});
}

// Noise does not compress: a 64^3 store needs about 450 KiB, on a disk of 128 KiB.
TEST(FullDisk, ImportFailsNamingTheStoreAndLeavesNothing) {
  TempDir d;
  std::string raw = d / "v.raw";
  write_raw(raw, make_volume({64, 64, 64}, DType::U8, 3));
  std::string mnt = d / "disk", keep = d / "left", err = d / "err.txt";
  std::string store = mnt + "/v.glstore";
  std::string cmd = sh_quoted(gridleap::test::gridleap_bin()) + " import " + sh_quoted(raw) +
                    " --dims 64,64,64 --dtype uint8 --brick 16 --compress none -q -o " + sh_quoted(store) +
                    " 2>" + sh_quoted(err);
  int rc = run_on_small_disk(mnt, 128, cmd, keep);
  if (rc < 0) GTEST_SKIP() << "cannot mount a small tmpfs here (neither root nor an unprivileged user namespace)";
  std::string msg = read_text(err);
  EXPECT_EQ(rc, 1) << msg;
  expect_one_line(msg, "import");
  EXPECT_NE(msg.find(store), std::string::npos) << msg;
  EXPECT_NE(msg.find("No space left on device"), std::string::npos) << msg;
  EXPECT_EQ(names_in(keep), std::set<std::string>{}) << "left on the full disk";
}

// Eight EXR frames of about 30 KiB each on a disk of 96 KiB: the frames written before the disk
// filled are whole, the one that did not fit is not there at all, nor any temporary.
TEST(FullDisk, BatchFailsNamingTheFrameAndLeavesOnlyWholeFrames) {
  TempDir d;
  std::string job = d / "job.json";
  write_file(job, R"({"dataset": "procedural:marschner-lobb?size=32", "width": 96, "height": 72,
      "format": "exr", "options": {"engine": "reference", "threads": 2},
      "camera_path": {"orbit": {"frames": 8, "axis": [0, 0, 1], "elevation": 20, "distance": 2.2}}})");
  std::string mnt = d / "disk", keep = d / "left", err = d / "err.txt";
  std::string cmd = sh_quoted(gridleap::test::gridleap_bin()) + " batch " + sh_quoted(job) + " --out " +
                    sh_quoted(mnt + "/frames") + " 2>" + sh_quoted(err) + " >/dev/null";
  int rc = run_on_small_disk(mnt, 96, cmd, keep);
  if (rc < 0) GTEST_SKIP() << "cannot mount a small tmpfs here (neither root nor an unprivileged user namespace)";
  std::string msg = read_text(err);
  EXPECT_EQ(rc, 1) << msg;
  expect_one_line(msg, "batch");
  EXPECT_NE(msg.find(mnt + "/frames/"), std::string::npos) << msg;
  EXPECT_NE(msg.find("No space left on device"), std::string::npos) << msg;
  ASSERT_TRUE(fs::is_directory(keep + "/frames"));
  int frames = 0;
  for (const auto& n : names_in(keep + "/frames")) {
    EXPECT_EQ(n.find(".tmp."), std::string::npos) << "a temporary is left: " << n;
    if (n.rfind("frame_", 0) != 0) continue;
    ++frames;
    auto bytes = read_file(keep + "/frames/" + n);
    gridleap::ImageRGBA img = gridleap::decode_exr_rgba(std::vector<uint8_t>(bytes.begin(), bytes.end()));
    EXPECT_EQ(img.width, 96) << n;
    EXPECT_EQ(img.height, 72) << n;
  }
  EXPECT_LT(frames, 8) << "the disk did not fill";
  std::printf("%d whole frames before the disk filled: %s", frames, msg.c_str());
}
