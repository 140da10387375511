// An interactive 3D view of a coloured point cloud for the single-file HTML report: the points
// are inlined (16-bit quantised positions and 8-bit colours, base64) and drawn by a small WebGL
// program (drag to orbit, wheel to zoom, double-click to reset). No network at view time.
#pragma once
#include <string>

#include "scene/point_cloud.h"

namespace dage {

// HTML fragment (canvas + data + script). At most max_points points, taken evenly.
// After its first frame the canvas carries data-drawn-pixels (non-background pixel count).
std::string CloudViewerHtml(const PointCloud& cloud, size_t max_points, const std::string& id);

// The report's error hook (first script of <head>): uncaught errors and console.error calls are
// counted on <html data-js-errors> and listed in #js-errors.
std::string ErrorHookScript();

}  // namespace dage
