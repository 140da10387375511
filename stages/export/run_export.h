// Export: COLMAP sparse model (text/binary) with multi-view tracks, COLMAP dense workspace,
// PLY, Bundler and glTF binary.
#pragma once
#include <string>
#include <vector>

#include "export/colmap_model.h"
#include "scene/frame.h"
#include "scene/prediction.h"
#include "stages/export/export_options.h"

namespace dage {

// Builds the COLMAP model from a prediction: cameras at the original resolution, tracks from
// the sparse model or from the pointmaps (occlusion-tested projections).
ColmapModel BuildColmapModel(const std::vector<Frame>& frames, const Prediction& pred, const ExportOptions& opt);

// Writes every requested format under out_dir. The Bundler export copies each frame's image from
// the file ingest recorded for it (Frame::image_path).
void RunExport(const std::vector<Frame>& frames, const Prediction& pred, const std::string& cloud_ply,
               const std::string& mesh_ply, const std::string& out_dir, const ExportOptions& opt);

}  // namespace dage
