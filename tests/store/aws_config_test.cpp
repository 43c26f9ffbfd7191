// Region, endpoint and credentials resolved from a given environment and shared files.
#include <gtest/gtest.h>

#include <fstream>
#include <map>

#include "core/error.h"
#include "store/aws_config.h"
#include "store_test_util.h"

using namespace gridleap;
using namespace gltest;

namespace {

struct Env {
  std::map<std::string, std::string> vars;
  EnvLookup lookup() const {
    return [this](const char* n) -> const char* {
      auto it = vars.find(n);
      return it == vars.end() ? nullptr : it->second.c_str();
    };
  }
};

struct Files {
  TempDir dir;
  Files() {
    std::filesystem::create_directories(dir.path / ".aws");
    std::ofstream(dir.file(".aws/credentials")) << "[default]\naws_access_key_id = AKDEFAULT\n"
                                                   "aws_secret_access_key = secret-default\n\n"
                                                   "# a comment\n[lab]\naws_access_key_id=AKLAB\n"
                                                   "aws_secret_access_key=secret-lab\naws_session_token = tok\n";
    std::ofstream(dir.file(".aws/config")) << "[default]\nregion = eu-west-1\n"
                                              "[profile lab]\nregion = eu-central-1\n"
                                              "endpoint_url = http://minio.local:9000/\n"
                                              "s3 =\n  addressing_style = path\n"
                                              "[profile half]\naws_access_key_id = AKHALF\n";
  }
  std::string home() const { return dir.path.string(); }
};

}  // namespace

TEST(AwsConfig, DefaultProfileFromHome) {
  Files f;
  Env e{{{"HOME", f.home()}}};
  AwsConfig c = resolve_aws_config(e.lookup());
  EXPECT_EQ(c.access_key, "AKDEFAULT");
  EXPECT_EQ(c.secret_key, "secret-default");
  EXPECT_EQ(c.session_token, "");
  EXPECT_EQ(c.region, "eu-west-1");
  EXPECT_EQ(c.endpoint, "");
}

TEST(AwsConfig, NamedProfileWithEndpoint) {
  Files f;
  Env e{{{"HOME", f.home()}, {"AWS_PROFILE", "lab"}}};
  AwsConfig c = resolve_aws_config(e.lookup());
  EXPECT_EQ(c.access_key, "AKLAB");
  EXPECT_EQ(c.secret_key, "secret-lab");
  EXPECT_EQ(c.session_token, "tok");
  EXPECT_EQ(c.region, "eu-central-1");
  EXPECT_EQ(c.endpoint, "http://minio.local:9000");
}

TEST(AwsConfig, EnvironmentWins) {
  Files f;
  Env e{{{"HOME", f.home()},
         {"AWS_PROFILE", "lab"},
         {"AWS_ACCESS_KEY_ID", "AKENV"},
         {"AWS_SECRET_ACCESS_KEY", "secret-env"},
         {"AWS_DEFAULT_REGION", "ap-south-1"},
         {"AWS_REGION", "us-west-2"},
         {"AWS_ENDPOINT_URL", "http://127.0.0.1:9/"}}};
  AwsConfig c = resolve_aws_config(e.lookup());
  EXPECT_EQ(c.access_key, "AKENV");
  EXPECT_EQ(c.secret_key, "secret-env");
  EXPECT_EQ(c.session_token, "");
  EXPECT_EQ(c.region, "us-west-2");
  EXPECT_EQ(c.endpoint, "http://127.0.0.1:9");
}

TEST(AwsConfig, FilesNamedByEnvironment) {
  Files f;
  Env e{{{"AWS_SHARED_CREDENTIALS_FILE", f.dir.file(".aws/credentials")},
         {"AWS_CONFIG_FILE", f.dir.file(".aws/config")},
         {"AWS_PROFILE", "lab"}}};
  EXPECT_EQ(resolve_aws_config(e.lookup()).access_key, "AKLAB");
}

TEST(AwsConfig, NoCredentialsMeansUnsigned) {
  Env e{{{"HOME", "/nonexistent"}}};
  AwsConfig c = resolve_aws_config(e.lookup());
  EXPECT_EQ(c.access_key, "");
  EXPECT_EQ(c.region, "us-east-1");
}

TEST(AwsConfig, BadProfilesAreClearErrors) {
  Files f;
  Env missing{{{"HOME", f.home()}, {"AWS_PROFILE", "nope"}}};
  try {
    resolve_aws_config(missing.lookup());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("AWS_PROFILE=nope: no such profile"), std::string::npos) << e.what();
  }
  Env half{{{"HOME", f.home()}, {"AWS_PROFILE", "half"}}};
  try {
    resolve_aws_config(half.lookup());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("without a secret access key"), std::string::npos) << e.what();
  }
}
