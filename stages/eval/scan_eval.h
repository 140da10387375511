// A reconstruction scored against a scan: alignment to the scan's frame, the protocols the
// options name, error clouds (eval/recon_error.ply, eval/scan_error.ply) and what the report
// draws.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fusion/alignment.h"
#include "scene/point_cloud.h"
#include "stages/eval/eval_options.h"
#include "stages/eval/scan_protocols.h"

namespace dage {

struct ScanEvalResult {
  nlohmann::json summary;                 // the summary's "scan" block
  Sim3 recon_to_scan;
  std::vector<TanksAndTemplesScore> tnt;  // one per tau (clouds and distances kept for the report)
  std::vector<Eth3dScore> eth3d;
  std::vector<float> recon_distance, scan_distance;  // of the first tau's clouds
  PointCloud recon_coloured, scan_coloured;          // coloured by distance, 0 .. colour_max
  double colour_max = 0;
  std::string units;
};

// init: reconstruction to scan frame, named by init_method for the summary.
ScanEvalResult EvaluateAgainstScan(const PointCloud& recon, const Sim3& init, const std::string& init_method, const EvalOptions& opt,
                                   const std::string& out_dir);

// Comma-separated positive numbers ("" gives an empty list); names the option on error.
std::vector<double> ParseNumberList(const std::string& text, const std::string& option);

}  // namespace dage
