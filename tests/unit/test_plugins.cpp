// Plugin loading: every way a file on the search path can fail is reported, never skipped.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "rhecs/domain/types.hpp"
#include "rhecs/engine/plugin.hpp"
#include "rhecs/engine/registry.hpp"

namespace fs = std::filesystem;

namespace {
const rhecs::PluginLoadEntry* entryFor(const rhecs::PluginLoadReport& r, const std::string& file_name) {
  for (auto& f : r.files)
    if (fs::path(f.path).filename() == file_name) return &f;
  return nullptr;
}
std::string problemsOf(const rhecs::PluginLoadEntry* e) {
  std::string out;
  if (e)
    for (auto& p : e->problems) out += p + "\n";
  return out;
}
}  // namespace

TEST(Plugins, TheTestPluginLoadsAndRegistersItsTypes) {
  rhecs::Registry r;
  auto report = r.loadPlugins({RHECS_TEST_PLUGIN_DIR});
  auto* e = entryFor(report, "rhecs_test.so");
  ASSERT_NE(e, nullptr);
  EXPECT_TRUE(e->loaded);
  EXPECT_EQ(e->plugin_name, "test_stages");
  EXPECT_TRUE(e->problems.empty()) << problemsOf(e);
  ASSERT_NE(r.findStage("test.source"), nullptr);
  EXPECT_EQ(r.findStage("test.source")->origin, e->path);
  EXPECT_NE(r.findResource("test.device"), nullptr);
}

TEST(Plugins, EachBadPluginIsReportedWithItsReason) {
  rhecs::Registry r;
  auto report = r.loadPlugins({RHECS_TEST_PLUGIN_DIR, RHECS_BAD_PLUGIN_DIR});

  auto* not_plugin = entryFor(report, "not_a_plugin.so");
  ASSERT_NE(not_plugin, nullptr);
  EXPECT_FALSE(not_plugin->loaded);
  EXPECT_NE(problemsOf(not_plugin).find("not a rhecs plugin: no 'rhecs_plugin_entry' entry point"), std::string::npos);

  auto* abi = entryFor(report, "wrong_abi.so");
  ASSERT_NE(abi, nullptr);
  EXPECT_FALSE(abi->loaded);
  // wrong_abi.so declares kPluginAbiVersion + 41: the message names both numbers, whatever the version is.
  const std::string mismatch = "ABI version mismatch: plugin built for ABI " + std::to_string(rhecs::kPluginAbiVersion + 41) +
                               ", this engine is ABI " + std::to_string(rhecs::kPluginAbiVersion);
  EXPECT_NE(problemsOf(abi).find(mismatch), std::string::npos)
      << problemsOf(abi);

  auto* garbage = entryFor(report, "garbage.so");
  ASSERT_NE(garbage, nullptr);
  EXPECT_FALSE(garbage->loaded);
  EXPECT_NE(problemsOf(garbage).find("dlopen failed:"), std::string::npos);
  EXPECT_NE(problemsOf(garbage).find("garbage.so"), std::string::npos);  // dlerror's text names the file

  auto* dup = entryFor(report, "duplicate.so");
  ASSERT_NE(dup, nullptr);
  EXPECT_TRUE(dup->loaded);
  std::string p = problemsOf(dup);
  EXPECT_NE(p.find("duplicate stage type 'test.source': already registered by " RHECS_TEST_PLUGIN_DIR "/rhecs_test.so"),
            std::string::npos) << p;
  EXPECT_NE(p.find("duplicate stage type 'dup.twice'"), std::string::npos) << p;
  EXPECT_NE(p.find("stage 'dup.bad_default' refused: parameter 'gain': default 50 is not valid"), std::string::npos) << p;
  // the first registration stands
  EXPECT_EQ(r.findStage("test.source")->origin, std::string(RHECS_TEST_PLUGIN_DIR) + "/rhecs_test.so");
  EXPECT_NE(r.findStage("dup.twice"), nullptr);
  EXPECT_EQ(r.findStage("dup.bad_default"), nullptr);
  EXPECT_EQ(report.problemCount(), 6u);
}

TEST(Plugins, ALaterCopyOfAPluginIsShadowedAndAMissingFolderNoted) {
  fs::path tmp = fs::temp_directory_path() / ("rhecs_shadow_" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  fs::copy_file(fs::path(RHECS_TEST_PLUGIN_DIR) / "rhecs_test.so", tmp / "rhecs_test.so",
                fs::copy_options::overwrite_existing);
  rhecs::Registry r;
  auto report = r.loadPlugins({RHECS_TEST_PLUGIN_DIR, tmp.string(), "/nonexistent/rhecs"});
  ASSERT_EQ(report.files.size(), 2u);
  EXPECT_TRUE(report.files[0].loaded);
  EXPECT_FALSE(report.files[1].loaded);
  EXPECT_NE(problemsOf(&report.files[1]).find("shadowed by a plugin of the same file name"), std::string::npos);
  ASSERT_EQ(report.missing_dirs.size(), 1u);
  EXPECT_EQ(report.missing_dirs[0], "/nonexistent/rhecs");
  fs::remove_all(tmp);
}

TEST(Plugins, SearchPathOrderIsExplicitThenEnvironmentThenNextToTheCoreLibrary) {
  ::setenv("RHECS_PLUGIN_PATH", "/env/one:/env/two", 1);
  auto dirs = rhecs::pluginSearchPath({"/explicit"});
  ::unsetenv("RHECS_PLUGIN_PATH");
  // Nothing else: a build-tree folder compiled in made an installed tool load the build's plugins.
  ASSERT_EQ(dirs.size(), 4u);
  EXPECT_EQ(dirs[0], "/explicit");
  EXPECT_EQ(dirs[1], "/env/one");
  EXPECT_EQ(dirs[2], "/env/two");
  EXPECT_TRUE(fs::equivalent(dirs[3], RHECS_PLUGIN_DIR)) << dirs[3];
}

TEST(Plugins, RegisteringOutsideAPluginLoadWithABadContractThrows) {
  rhecs::Registry r;
  EXPECT_THROW(r.addStage(rhecs::StageContract("nodot", "bad name"), nullptr), std::logic_error);
}

TEST(Plugins, OnlyEvaluationStagesMayTakeGroundTruth) {
  rhecs::Registry r;
  rhecs::StageContract cheat("ctl.cheat", "a controller that reads the truth");
  cheat.input<rhecs::GroundTruth>("truth", "the answer");
  try {
    r.addStage(cheat, nullptr);
    ADD_FAILURE() << "a non-evaluation stage reading ground truth was registered";
  } catch (const std::logic_error& e) {
    EXPECT_NE(std::string(e.what()).find("takes ground truth ('truth.ground_truth'): declare the stage .evaluation()"),
              std::string::npos) << e.what();
  }
  rhecs::StageContract judge("eval.judge", "compares with the truth");
  judge.input<rhecs::GroundTruth>("truth", "the answer").evaluation();
  EXPECT_NO_THROW(r.addStage(judge, nullptr));
  EXPECT_NE(r.findStage("eval.judge"), nullptr);
}
