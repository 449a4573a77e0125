// `semmap calibrate --check` through the real binary: the drift check runs on a synthetic street
// and reports start and final errors, perturbations past what a drift check corrects are usage
// errors (exit 2), and a start past the refinement's reach runs with a warning.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "tests/common/test_data.hpp"

namespace semmap {
namespace {

const std::string kStreet = "'sim:street?frames=1&seed=5&width=640&height=240'";

TEST(CalibrateCli, DriftCheckReportsStartAndFinalErrors) {
  std::string out;
  ASSERT_EQ(test::runSemmap("calibrate --check " + kStreet + " --perturb 0.5,0,0,0,0.02,0 --json", &out), 0) << out;
  // The output holds stderr's progress lines, then the JSON object.
  const auto brace = out.find("\n{");
  ASSERT_NE(brace, std::string::npos) << out;
  const auto j = nlohmann::json::parse(out.substr(brace + 1));
  EXPECT_NEAR(j["start"]["rotation_error_deg"].get<double>(), 0.5, 1e-6);
  EXPECT_NEAR(j["start"]["translation_error_m"].get<double>(), 0.02, 1e-9);
  EXPECT_GE(j["final"]["score"].get<double>(), j["start"]["score"].get<double>());
  EXPECT_EQ(out.find("warning"), std::string::npos);
}

TEST(CalibrateCli, PerturbationsADriftCheckCannotMeanAreUsageErrors) {
  std::string out;
  EXPECT_EQ(test::runSemmap("calibrate --check " + kStreet + " --perturb 0,0,0,0,0,50", &out), 2) << out;
  EXPECT_NE(out.find("--perturb: at most"), std::string::npos) << out;
  EXPECT_EQ(test::runSemmap("calibrate --check " + kStreet + " --perturb 1e308,0,0,0,0,0", &out), 2) << out;
  EXPECT_EQ(test::runSemmap("calibrate --check " + kStreet + " --perturb inf,0,0,0,0,0", &out), 2) << out;
  EXPECT_EQ(test::runSemmap("calibrate --check " + kStreet + " --perturb 1,2,3", &out), 2) << out;
  EXPECT_EQ(test::runSemmap("calibrate " + kStreet + " --perturb 1,0,0,0,0,0", &out), 2) << out;
  EXPECT_NE(out.find("--perturb needs --check"), std::string::npos) << out;
}

TEST(CalibrateCli, AStartPastTheSearchesReachRunsWithAWarning) {
  std::string out;
  ASSERT_EQ(test::runSemmap("calibrate --check " + kStreet + " --perturb 6,0,0,0,0,0", &out), 0) << out;
  EXPECT_NE(out.find("past the refinement's reach"), std::string::npos) << out;
}

}  // namespace
}  // namespace semmap
