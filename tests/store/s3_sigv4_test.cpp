// SigV4 against AWS's published examples: the Signature Version 4 test suite (get-vanilla,
// get-vanilla-query-order-key-case; credentials AKIDEXAMPLE) and the S3 API reference's GET
// Object example (examplebucket/test.txt with a Range header).
#include <gtest/gtest.h>

#include "store/s3_sigv4.h"

using namespace gridleap;

namespace {
const char kSuiteKey[] = "AKIDEXAMPLE";
const char kSuiteSecret[] = "wJalrXUtnFEMI/K7MDENG+bPxRfiCYEXAMPLEKEY";
}  // namespace

TEST(SigV4, EmptyPayloadHash) { EXPECT_EQ(sigv4::sha256_hex(""), sigv4::kEmptySha256); }

TEST(SigV4, SuiteGetVanilla) {
  auto s = sigv4::sign("GET", "/", "", {{"Host", "example.amazonaws.com"}, {"X-Amz-Date", "20150830T123600Z"}},
                       sigv4::kEmptySha256, "20150830T123600Z", "us-east-1", "service", kSuiteKey, kSuiteSecret);
  EXPECT_EQ(s.canonical_request,
            "GET\n/\n\nhost:example.amazonaws.com\nx-amz-date:20150830T123600Z\n\nhost;x-amz-date\n"
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(s.string_to_sign,
            "AWS4-HMAC-SHA256\n20150830T123600Z\n20150830/us-east-1/service/aws4_request\n"
            "bb579772317eb040ac9ed261061d46c1f17a8133879d6129b6e1c25292927e63");
  EXPECT_EQ(s.authorization,
            "AWS4-HMAC-SHA256 Credential=AKIDEXAMPLE/20150830/us-east-1/service/aws4_request, "
            "SignedHeaders=host;x-amz-date, "
            "Signature=5fa00fa31553b73ebf1942676e86291e8372ff2a2260956d9b8aae1d763fbf31");
}

TEST(SigV4, SuiteGetVanillaQueryOrderKeyCase) {
  std::string q = sigv4::canonical_query({{"Param2", "value2"}, {"Param1", "value1"}});
  EXPECT_EQ(q, "Param1=value1&Param2=value2");
  auto s = sigv4::sign("GET", "/", q, {{"Host", "example.amazonaws.com"}, {"X-Amz-Date", "20150830T123600Z"}},
                       sigv4::kEmptySha256, "20150830T123600Z", "us-east-1", "service", kSuiteKey, kSuiteSecret);
  EXPECT_EQ(s.signature, "b97d918cfa904a5beff61c982a1b6f458b799221646efd99d3219ec94cdf2500");
}

TEST(SigV4, S3GetObjectExample) {
  auto s = sigv4::sign("GET", "/test.txt", "",
                       {{"Host", "examplebucket.s3.amazonaws.com"},
                        {"Range", "bytes=0-9"},
                        {"x-amz-content-sha256", sigv4::kEmptySha256},
                        {"x-amz-date", "20130524T000000Z"}},
                       sigv4::kEmptySha256, "20130524T000000Z", "us-east-1", "s3", "AKIAIOSFODNN7EXAMPLE",
                       "wJalrXUtnFEMI/K7MDENG/bPxRfiCYEXAMPLEKEY");
  EXPECT_EQ(s.canonical_request,
            "GET\n/test.txt\n\nhost:examplebucket.s3.amazonaws.com\nrange:bytes=0-9\n"
            "x-amz-content-sha256:e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855\n"
            "x-amz-date:20130524T000000Z\n\nhost;range;x-amz-content-sha256;x-amz-date\n"
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(s.string_to_sign,
            "AWS4-HMAC-SHA256\n20130524T000000Z\n20130524/us-east-1/s3/aws4_request\n"
            "7344ae5b7ee6c3e7e6b0fe0640412a37625d1fbfff95c48bbb2dc43964946972");
  EXPECT_EQ(s.signature, "f0e8bdb87c964420e857bd35b5d6ed310bd44f0170aba48dd91039c6036bdb41");
}

TEST(SigV4, UriEncoding) {
  EXPECT_EQ(sigv4::uri_encode("a b/c~d_e.f-g+h", true), "a%20b/c~d_e.f-g%2Bh");
  EXPECT_EQ(sigv4::uri_encode("a/b", false), "a%2Fb");
  EXPECT_EQ(sigv4::uri_encode("\xc3\xa9", true), "%C3%A9");
}
