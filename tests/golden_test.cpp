// The golden regression test: a small deterministic run per engine (the 60-grain test scene, a
// fill and 2 taps) against η, Z and C per rest state stored in tests/golden/. Same scene, seed
// and thread count give the same bits, so today the values match to the last digit; the
// tolerances (η 0.1%, Z and C 0.5%, relative) fail any 1% shift of η. A fill is chaotic: a
// change of the arithmetic at the last bit moves this 60-grain packing by more than that
// (measured: the free rotation's series for sincos, accurate to 1e-22, moved η by 0.5% and C by
// 2%), so an optimisation that changes the bits, like an intentional physics change,
// regenerates the files (INTERLOCK_UPDATE_GOLDEN=1 ./build/tests/test_golden) in the same
// commit, with a sentence in the commit message saying why; only a change of the same bits
// passes untouched.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "io/run_file.hpp"
#include "commands/run.hpp"

using namespace interlock;
namespace fs = std::filesystem;

namespace {

const fs::path kSource = INTERLOCK_SOURCE_DIR;

class Golden : public ::testing::TestWithParam<std::string> {};

}  // namespace

TEST_P(Golden, SmallRunMatchesTheStoredValues) {
  const fs::path dir = fs::temp_directory_path() / "interlock-tests";
  fs::create_directories(dir);
  commands::RunOptions o;
  o.scenePath = (kSource / "tests/scenes/kill-resume.toml").string();
  o.engine = GetParam();
  o.taps = 2;
  o.output = (dir / ("golden-" + GetParam() + ".h5")).string();
  o.force = true;
  o.progress = false;
  std::ostringstream out, err;
  ASSERT_EQ(commands::runScene(o, out, err), 0) << err.str();
  const io::RunRecord r = io::readRun(o.output);
  const fs::path golden = kSource / "tests/golden" / ("kill-resume-2-taps-" + GetParam() + ".txt");
  const char* names[] = {"eta", "Z", "C"};
  const double tolerance[] = {1e-3, 5e-3, 5e-3};
  if (std::getenv("INTERLOCK_UPDATE_GOLDEN")) {
    std::ofstream file(golden);
    file << "# tap eta Z C: tests/golden_test.cpp, engine " << GetParam() << "\n" << std::setprecision(17);
    for (std::size_t t = 0; t < r.tapCount(); ++t)
      file << t << " " << r.taps.at("eta")[t] << " " << r.taps.at("Z")[t] << " " << r.taps.at("C")[t] << "\n";
    GTEST_SKIP() << "wrote " << golden;
  }
  std::ifstream file(golden);
  ASSERT_TRUE(file) << golden << " missing";
  std::string line;
  std::getline(file, line);  // the header
  std::size_t rows = 0;
  for (long tap; file >> tap;) {
    double expected[3];
    file >> expected[0] >> expected[1] >> expected[2];
    ASSERT_LT(static_cast<std::size_t>(tap), r.tapCount());
    for (int q = 0; q < 3; ++q)
      EXPECT_NEAR(r.taps.at(names[q])[static_cast<std::size_t>(tap)], expected[q], tolerance[q] * std::abs(expected[q]))
          << names[q] << " at rest state " << tap;
    ++rows;
  }
  EXPECT_EQ(rows, r.tapCount());
}

INSTANTIATE_TEST_SUITE_P(AllEngines, Golden, ::testing::Values("dem", "bullet"),
                         [](const ::testing::TestParamInfo<std::string>& p) { return p.param; });
