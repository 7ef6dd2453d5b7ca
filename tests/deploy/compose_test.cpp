// deploy/docker-compose.yml against the build and the tree, without a Docker engine: every
// service's command names an executable the build produces (build/<vendor>/bin, every built
// flavour) and only options that executable's --help lists; every healthcheck is
// `binpick health <its service>`; every file the commands name in the cell folder exists, and
// the data mounts sit where the commands' --data looks; the named volumes are declared; the
// bridge override and the two-cells env files name only what the compose file has.
// Variables take their defaults (${VAR:-default}), as `docker-compose config` gives them.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

std::string env(const char* name) {
  const char* v = std::getenv(name);
  if (!v || !*v) throw std::runtime_error(std::string(name) + " is not set (run under ctest)");
  return v;
}

fs::path deploy_dir() { return fs::path(env("BINPICK_SOURCE_DIR")) / "deploy"; }

std::vector<std::string> vendors() {
  std::vector<std::string> out;
  std::istringstream items(env("BINPICK_VENDORS"));
  for (std::string v; std::getline(items, v, ';');) out.push_back(v);
  return out;
}

// ${VAR:-default} and ${VAR} as docker-compose reads them with VAR unset.
std::string with_defaults(const std::string& text) {
  static const std::regex variable(R"(\$\{[A-Z_][A-Z0-9_]*(:-([^}]*))?\})");
  return std::regex_replace(text, variable, "$2");
}

// YAML merge keys (<<: *anchor), which yaml-cpp leaves as a plain "<<" key: the map's own
// keys win over the merged ones, as in docker-compose.
YAML::Node merged(const YAML::Node& node) {
  if (!node.IsMap()) return node;
  YAML::Node out(YAML::NodeType::Map);
  for (const auto& kv : node) {
    const auto key = kv.first.as<std::string>();
    if (key != "<<") out[key] = merged(kv.second);
  }
  if (node["<<"]) {
    for (const auto& kv : merged(node["<<"])) {
      const auto key = kv.first.as<std::string>();
      if (!out[key]) out[key] = kv.second;
    }
  }
  return out;
}

std::vector<std::string> words(const YAML::Node& sequence) {
  std::vector<std::string> out;
  for (const auto& w : sequence) out.push_back(with_defaults(w.as<std::string>()));
  return out;
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// What `<executable> --help` prints (stdout and stderr).
std::string help_of(const fs::path& executable) {
  std::string out;
  FILE* pipe = popen(("'" + executable.string() + "' --help 2>&1").c_str(), "r");
  if (!pipe) return out;
  std::array<char, 4096> buffer{};
  while (const auto n = fread(buffer.data(), 1, buffer.size(), pipe)) out.append(buffer.data(), n);
  pclose(pipe);
  return out;
}

// The compose file's services, merge keys resolved.
std::map<std::string, YAML::Node> services(const fs::path& file) {
  std::map<std::string, YAML::Node> out;
  for (const auto& kv : YAML::LoadFile(file.string())["services"]) {
    out[kv.first.as<std::string>()] = merged(kv.second);
  }
  return out;
}

struct Mount {
  std::string source, target;
};

std::vector<Mount> mounts(const YAML::Node& service) {
  std::vector<Mount> out;
  for (const auto& v : words(service["volumes"])) {
    const auto colon = v.find(':');
    const auto rest = v.substr(colon + 1);
    out.push_back({v.substr(0, colon), rest.substr(0, rest.find(':'))});
  }
  return out;
}

// The value after `option` in a command, or "".
std::string option_value(const std::vector<std::string>& command, const std::string& option) {
  for (std::size_t i = 0; i + 1 < command.size(); ++i) {
    if (command[i] == option) return command[i + 1];
  }
  return "";
}

const std::set<std::string> cell_services = {
    "camera", "detector", "pose-estimator", "grasp-planner", "sequencer", "robot-gateway", "sim"};

TEST(Compose, EveryExecutableIsAServiceAndTheSimHasItsProfile) {
  const auto s = services(deploy_dir() / "docker-compose.yml");
  std::set<std::string> names;
  for (const auto& [name, service] : s) names.insert(name);
  EXPECT_EQ(names, cell_services);
  for (const auto& [name, service] : s) {
    EXPECT_EQ(service["restart"].as<std::string>(""), "unless-stopped") << name;
    const bool in_sim_profile =
        service["profiles"] && words(service["profiles"]) == std::vector<std::string>{"sim"};
    EXPECT_EQ(in_sim_profile, name == "sim") << name;
  }
}

TEST(Compose, CommandsNameBuiltExecutablesAndTheirOptions) {
  for (const auto& [name, service] : services(deploy_dir() / "docker-compose.yml")) {
    const auto command = words(service["command"]);
    ASSERT_FALSE(command.empty()) << name;
    EXPECT_EQ(command[0], "binpick-" + name) << name;
    for (const auto& vendor : vendors()) {
      const auto executable = fs::path(env("BINPICK_BUILD_DIR")) / vendor / "bin" / command[0];
      ASSERT_TRUE(fs::is_regular_file(executable)) << executable << " is not built";
      const auto help = help_of(executable);
      for (const auto& word : command) {
        if (word.starts_with("--")) {
          EXPECT_NE(help.find(word + " "), std::string::npos)
              << name << ": " << word << " is not an option of " << executable;
        }
      }
    }
  }
}

TEST(Compose, HealthchecksAskBinpickHealthForTheirService) {
  for (const auto& [name, service] : services(deploy_dir() / "docker-compose.yml")) {
    const auto test = words(service["healthcheck"]["test"]);
    ASSERT_GE(test.size(), 4u) << name;
    EXPECT_EQ(test[0], "CMD") << name;
    EXPECT_EQ(test[1], "binpick") << name;
    EXPECT_EQ(test[2], "health") << name;
    EXPECT_EQ(test[3], name) << name;
    // On the service's own domain.
    EXPECT_EQ(option_value(test, "--domain"), option_value(words(service["command"]), "--domain"))
        << name;
    for (const auto& vendor : vendors()) {
      EXPECT_TRUE(
          fs::is_regular_file(fs::path(env("BINPICK_BUILD_DIR")) / vendor / "bin" / "binpick"));
    }
  }
}

TEST(Compose, MountedConfigFilesExistAndDataMountsSitUnderData) {
  const auto file = deploy_dir() / "docker-compose.yml";
  const auto top = YAML::LoadFile(file.string());
  for (const auto& [name, service] : services(file)) {
    const auto command = words(service["command"]);
    const auto data = option_value(command, "--data");
    for (const auto& m : mounts(service)) {
      if (!m.source.starts_with(".") && !m.source.starts_with("/")) {
        EXPECT_TRUE(top["volumes"][m.source]) << name << ": volume " << m.source << " undeclared";
        continue;
      }
      const auto source = deploy_dir() / m.source;
      if (m.target == "/etc/binpick") {
        // The cell folder: every file a command names in it exists in the default folder.
        ASSERT_TRUE(fs::is_directory(source)) << name << ": " << source;
        for (const auto& word : command) {
          if (!word.starts_with("/etc/binpick/")) continue;
          EXPECT_TRUE(fs::is_regular_file(source / word.substr(13))) << name << ": " << word;
        }
      } else {
        // Written by `binpick cell prepare`: where the service's --data looks for it.
        EXPECT_EQ(fs::path(m.target).parent_path().string(), data) << name << ": " << m.target;
        const auto folder = fs::path(m.target).filename().string();
        EXPECT_TRUE(folder == "calibration" || folder == "parts") << name << ": " << m.target;
        EXPECT_EQ(fs::path(m.source).filename().string(), folder) << name << ": " << m.source;
      }
    }
  }
  // The sequencer's pick journal (<data>/journal/) is a named volume.
  bool journal = false;
  for (const auto& m : mounts(services(file)["sequencer"])) {
    journal = journal || (m.target == "/var/lib/binpick/journal" && top["volumes"][m.source]);
  }
  EXPECT_TRUE(journal);
}

TEST(Compose, OverridesAndEnvFilesNameOnlyWhatTheComposeFileHas) {
  const auto base = services(deploy_dir() / "docker-compose.yml");
  for (const auto& [name, service] : services(deploy_dir() / "docker-compose.bridge.yml")) {
    EXPECT_TRUE(base.count(name)) << "docker-compose.bridge.yml: unknown service " << name;
  }
  const auto compose = read_text(deploy_dir() / "docker-compose.yml");
  for (const auto* env_file : {"two-cells/cell-1.env", "two-cells/cell-2.env"}) {
    std::istringstream lines(read_text(deploy_dir() / env_file));
    int variables = 0;
    for (std::string line; std::getline(lines, line);) {
      if (line.empty() || line[0] == '#') continue;
      const auto variable = line.substr(0, line.find('='));
      EXPECT_NE(compose.find("${" + variable), std::string::npos)
          << env_file << ": " << variable << " is not used by docker-compose.yml";
      ++variables;
    }
    EXPECT_GT(variables, 0) << env_file;
  }
}

}  // namespace
