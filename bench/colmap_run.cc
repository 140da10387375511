#include "bench/colmap_run.h"

#include <chrono>
#include <cstdlib>
#include <filesystem>

#include "export/colmap_model.h"

namespace dage::bench {
namespace fs = std::filesystem;

ColmapSparseRun RunColmapSparse(const std::string& image_dir, const std::string& ws, const std::string& extractor_args) {
  fs::remove_all(ws);
  fs::create_directories(ws + "/sparse");
  const std::string db = ws + "/database.db", log = " >> " + ws + "/log.txt 2>&1";
  const std::string cmds[] = {
      "colmap feature_extractor --database_path " + db + " --image_path " + image_dir + " --SiftExtraction.use_gpu 0 " + extractor_args,
      "colmap exhaustive_matcher --database_path " + db + " --SiftMatching.use_gpu 0",
      "colmap mapper --database_path " + db + " --image_path " + image_dir + " --output_path " + ws + "/sparse"};
  ColmapSparseRun run;
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& c : cmds)
    if (std::system(("QT_QPA_PLATFORM=offscreen " + c + log).c_str()) != 0) break;  // the mapper exits non-zero when it builds no model
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& e : fs::directory_iterator(ws + "/sparse")) {
    try {
      const ColmapModel m = ReadColmapModel(e.path().string());
      if (int(m.images.size()) > run.registered) {
        run.registered = int(m.images.size());
        run.model_dir = e.path().string();
      }
    } catch (...) {
    }
  }
  return run;
}

}  // namespace dage::bench
