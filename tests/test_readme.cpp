// Every command of the README's ```sh blocks runs as written (in order, in a scratch directory
// that sees the repository's scenes/ and python/ and this build's shaker as
// build/drivers/shaker), except the two scripts that install and build (scripts/*.sh).
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

std::vector<std::string> readme_commands() {
  std::ifstream in(std::string(SHAKER_SOURCE_DIR) + "/README.md");
  std::vector<std::string> out;
  std::string line;
  bool in_sh = false;
  while (std::getline(in, line)) {
    if (line.rfind("```", 0) == 0) {
      in_sh = !in_sh && line == "```sh";
      continue;
    }
    if (!in_sh || line.empty() || line[0] == '#' || line.rfind("scripts/", 0) == 0) continue;
    out.push_back(line);
  }
  return out;
}

}  // namespace

TEST(ReadmeCommands, EveryCommandRunsAsWritten) {
  const std::vector<std::string> commands = readme_commands();
  ASSERT_GE(commands.size(), 15u) << "README.md lost its command blocks";
  const fs::path dir =
      fs::temp_directory_path() / ("shaker_test_readme_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "build" / "drivers");
  fs::create_symlink(SHAKER_BINARY, dir / "build" / "drivers" / "shaker");
  fs::create_symlink(fs::path(SHAKER_SOURCE_DIR) / "scenes", dir / "scenes");
  fs::create_symlink(fs::path(SHAKER_SOURCE_DIR) / "python", dir / "python");
  for (const auto& c : commands) {
    const std::string cmd = "cd '" + dir.string() + "' && bash -c '" + [&] {
      std::string q;
      for (char ch : c) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
      return q;
    }() + "' > out.txt 2>&1";
    const int rc = std::system(cmd.c_str());
    std::ifstream log(dir / "out.txt");
    std::stringstream ss;
    ss << log.rdbuf();
    EXPECT_EQ(rc, 0) << c << "\n" << ss.str().substr(0, 3000);
  }
  // What the commands promise: a plain bulk run has its final frame; the export exists.
  EXPECT_TRUE(fs::exists(dir / "frames.gsd"));
  EXPECT_TRUE(fs::exists(dir / "all.h5"));
  EXPECT_TRUE(fs::exists(dir / "figures" / "series_quench.png"));
}
