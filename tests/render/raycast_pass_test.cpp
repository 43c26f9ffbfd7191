// How a pass under a control hook groups its fine pieces into submissions: the pieces that
// continue one dispatch, as many as the last submission's rate says fit the submission's time.
// No GPU (the pipelines are only compared).
#include "render/raycast_pass.h"

#include <gtest/gtest.h>

namespace gridleap::vkr {
namespace {

using Part = RaycastPass::Part;

VkPipeline pipe(uintptr_t k) { return reinterpret_cast<VkPipeline>(k); }

std::vector<Part> fine(uint32_t pieces, uint32_t groups, VkPipeline p = pipe(1)) {
  std::vector<Part> v;
  for (uint32_t i = 0; i < pieces; ++i) v.push_back({p, i * groups, groups});
  return v;
}

TEST(RaycastPass, ASubmissionTakesAsManyPiecesAsItsRateFits) {
  auto parts = fine(40, 10);
  const double t = RaycastPass::kSubmissionMs;
  EXPECT_EQ(RaycastPass::submission_size(parts, 0, 0.0), 1u) << "no rate yet: one piece";
  EXPECT_EQ(RaycastPass::submission_size(parts, 0, t / 40.0), 4u) << "4 ms at 40 groups";
  EXPECT_EQ(RaycastPass::submission_size(parts, 0, t / 39.0), 3u);
  EXPECT_EQ(RaycastPass::submission_size(parts, 5, t / 100.0), 10u);
  EXPECT_EQ(RaycastPass::submission_size(parts, 0, t), 1u) << "a piece slower than the aim still runs";
  EXPECT_EQ(RaycastPass::submission_size(parts, 36, t / 1000.0), 4u) << "to the end, not past it";
  EXPECT_EQ(RaycastPass::submission_size(parts, 39, t / 1000.0), 1u);
}

TEST(RaycastPass, OnlyPiecesThatContinueOneDispatchAreTakenTogether) {
  const double fast = RaycastPass::kSubmissionMs / 1e6;
  auto parts = fine(6, 8);
  parts.push_back({pipe(2), 48, 100});  // the march-free variant after the marching pieces
  EXPECT_EQ(RaycastPass::submission_size(parts, 0, fast), 6u);
  EXPECT_EQ(RaycastPass::submission_size(parts, 6, fast), 1u);

  auto gap = fine(4, 8);
  gap[2].base += 1;  // not the next workgroups of the same dispatch
  EXPECT_EQ(RaycastPass::submission_size(gap, 0, fast), 2u);

  std::vector<Part> raster = {{pipe(1), 0, 8, 6}, {pipe(1), 8, 8}};  // a 2D dispatch stays alone
  EXPECT_EQ(RaycastPass::submission_size(raster, 0, fast), 1u);
}

}  // namespace
}  // namespace gridleap::vkr
