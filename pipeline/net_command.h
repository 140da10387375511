// `dage net`: runs the DAGE network on images and dumps its named intermediates.
#pragma once
#include <string>
#include <vector>

namespace CLI { class App; }

namespace dage {

struct DageNetFlags {
  std::string config, section = "tiny", weights, dump;
  int hr_tokens = 3600;
  std::vector<std::string> images;
  std::string device = "cpu";
};

void AddDageNetOptions(CLI::App* app, DageNetFlags& f);
int RunDageNet(const DageNetFlags& f);

}  // namespace dage
