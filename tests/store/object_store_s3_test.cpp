// The S3 transport against moto in server mode with signature checking on: bytes and a
// converged render equal to the local file's, keys under a prefix, a missing key, and a wrong
// secret refused (SignatureDoesNotMatch) with a message naming the object, never the secret.
#include <stdlib.h>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "store/object_store.h"
#include "store/store.h"
#include "store_test_util.h"
#include "remote_servers.h"

using namespace gridleap;
using namespace gltest;

namespace {

// Sets environment variables for the scope (the S3 client reads them when a store opens).
class ScopedEnv {
 public:
  explicit ScopedEnv(const std::vector<std::string>& vars) {
    for (auto& v : vars) {
      auto eq = v.find('=');
      std::string name = v.substr(0, eq);
      const char* old = std::getenv(name.c_str());
      saved_.emplace_back(name, old ? std::optional<std::string>(old) : std::nullopt);
      ::setenv(name.c_str(), v.substr(eq + 1).c_str(), 1);
    }
  }
  ~ScopedEnv() {
    for (auto& [n, v] : saved_)
      if (v)
        ::setenv(n.c_str(), v->c_str(), 1);
      else
        ::unsetenv(n.c_str());
  }

 private:
  std::vector<std::pair<std::string, std::optional<std::string>>> saved_;
};

// One moto server for the suite: starting it takes a second or two.
class S3Store : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    data = new TempDir;
    store = make_test_store(*data, "vol.glstore");
    moto = new Moto("lab", {"vol.glstore=" + store, "sets/a/vol.glstore=" + store});
  }
  static void TearDownTestSuite() {
    delete moto;
    delete data;
    moto = nullptr;
    data = nullptr;
  }
  void SetUp() override {
    if (!moto->why_not.empty()) GTEST_SKIP() << moto->why_not;
  }
  static TempDir* data;
  static std::string store;
  static Moto* moto;
  TempDir work;
};

TempDir* S3Store::data = nullptr;
std::string S3Store::store;
Moto* S3Store::moto = nullptr;

}  // namespace

TEST_F(S3Store, BytesEqualTheLocalFile) {
  ScopedEnv env(moto->env(moto->secret_key));
  std::string want = slurp(store);
  auto os = open_object_store("s3://lab/sets/a");
  EXPECT_EQ(os->url("vol.glstore"), "s3://lab/sets/a/vol.glstore");
  EXPECT_EQ(os->size("vol.glstore"), want.size());
  auto whole = os->get("vol.glstore");
  ASSERT_TRUE(whole);
  EXPECT_EQ(std::string(whole->begin(), whole->end()), want);
  EXPECT_FALSE(os->get("missing.glstore"));
  auto part = os->get_range("vol.glstore", 1000, 333);
  EXPECT_EQ(std::string(part.begin(), part.end()), want.substr(1000, 333));
  auto tail = os->get_tail("vol.glstore", 77);  // a suffix Range, signed as any other GET
  EXPECT_EQ(tail.size, want.size());
  EXPECT_EQ(std::string(tail.bytes.begin(), tail.bytes.end()), want.substr(want.size() - 77));
  EXPECT_EQ(os->stats().retries, 0u);
}

TEST_F(S3Store, InfoAndRenderEqualTheLocalFile) {
  auto env = moto->env(moto->secret_key);
  auto li = run_gridleap("info " + store, work), ri = run_gridleap("info s3://lab/vol.glstore", work, env);
  ASSERT_EQ(li.rc, 0) << li.err;
  ASSERT_EQ(ri.rc, 0) << ri.err;
  auto lj = nlohmann::json::parse(li.out), rj = nlohmann::json::parse(ri.out);
  for (auto* j : {&lj, &rj}) j->erase("source");
  EXPECT_EQ(lj, rj);
  std::string args = " --engine reference --size 96x64";
  auto lr = run_gridleap("render " + store + " -o " + work.file("l.png") + args, work);
  auto rr = run_gridleap("render s3://lab/vol.glstore -o " + work.file("r.png") + args, work, env);
  ASSERT_EQ(lr.rc, 0) << lr.err;
  ASSERT_EQ(rr.rc, 0) << rr.err;
  EXPECT_EQ(slurp(work.file("l.png")), slurp(work.file("r.png")));
}

TEST_F(S3Store, WrongSecretIsRefusedWithoutShowingIt) {
  const std::string wrong = "not-the-secret-0123456789";
  ScopedEnv env(moto->env(wrong));
  std::string err = error_of([] { Store s("s3://lab/vol.glstore"); });
  EXPECT_EQ(err.rfind("s3://lab/vol.glstore: HTTP 403 Forbidden: SignatureDoesNotMatch", 0), 0u) << err;
  EXPECT_EQ(err.find(wrong), std::string::npos) << err;
  EXPECT_EQ(err.find(moto->secret_key), std::string::npos) << err;

  auto r = run_gridleap("render s3://lab/vol.glstore -o " + work.file("x.png"), work, moto->env(wrong));
  EXPECT_EQ(r.rc, 1);
  EXPECT_NE(r.err.find("s3://lab/vol.glstore: HTTP 403 Forbidden: SignatureDoesNotMatch"), std::string::npos)
      << r.err;
  EXPECT_EQ(r.err.find(wrong), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(work.file("x.png")));
}

TEST_F(S3Store, MissingObjectIsNotFound) {
  ScopedEnv env(moto->env(moto->secret_key));
  std::string err = error_of([] { Store s("s3://lab/nope.glstore"); });
  EXPECT_EQ(err, "s3://lab/nope.glstore: not found (HTTP 404 Not Found)");
}
