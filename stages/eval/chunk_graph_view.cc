#include "stages/eval/chunk_graph_view.h"

#include <algorithm>
#include <map>
#include <sstream>

#include "stages/eval/html_text.h"
#include "stages/eval/svg_plot.h"

namespace dage {
namespace {

std::string ChunkColour(int c, int chunks) { return FalseColourHex(chunks > 1 ? double(c) / (chunks - 1) : 0.0); }

std::string Cell(const std::string& s) { return "<td>" + HtmlEscape(s) + "</td>"; }

}  // namespace

ChunkGraphView MakeChunkGraphView(const nlohmann::json& graph, const std::vector<int>& centres_frame) {
  ChunkGraphView v;
  v.chunks = int(graph.value("chunks", nlohmann::json::array()).size());
  v.centres_of_chunk.resize(v.chunks);
  const std::vector<int> owner = graph.value("frame_chunk", std::vector<int>{});
  std::map<int, int> centre_of_frame;
  for (int k = 0; k < int(centres_frame.size()); ++k) {
    const int f = centres_frame[k];
    centre_of_frame[f] = k;
    if (f >= 0 && f < int(owner.size()) && owner[f] >= 0 && owner[f] < v.chunks) v.centres_of_chunk[owner[f]].push_back(k);
  }
  for (const auto& l : graph.value("loops", nlohmann::json::array())) {
    if (!l.value("accepted", false)) {
      ++v.loops_rejected;
      continue;
    }
    ++v.loops_accepted;
    const auto a = centre_of_frame.find(l.value("i", -1)), b = centre_of_frame.find(l.value("j", -1));
    if (a != centre_of_frame.end() && b != centre_of_frame.end()) v.loop_edges.push_back({a->second, b->second});
  }
  return v;
}

std::string ChunkGraphSection(const nlohmann::json& graph, const ChunkGraphView& view, const std::vector<Eigen::Vector3d>& centres,
                              const std::string& units) {
  std::ostringstream o;
  o << "<h2>Chunks</h2><p class='note'>" << view.chunks << " chunks of " << graph.value("chunk_size", 0) << " frames overlapping by "
    << graph.value("overlap", 0) << ", joined by " << HtmlEscape(graph.value("alignment", std::string("Sim(3)"))) << "; " << view.loops_accepted
    << " loops accepted, " << view.loops_rejected << " rejected. Colour: the chunk each frame's pose and pointmap came from; dark lines: accepted loops.</p>";
  // Top view: the two widest axes of the aligned centres.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e30), hi = -lo;
  for (const auto& p : centres) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  const Eigen::Vector3d span = hi - lo;
  int order[3] = {0, 1, 2};
  std::sort(order, order + 3, [&](int a, int b) { return span(a) > span(b); });
  const int ax = order[0], ay = order[1];
  const char* names[3] = {"x", "y", "z"};
  PlotSpec spec = MakeSpec("Trajectory by chunk, top view", std::string(names[ax]) + " (" + units + ")", std::string(names[ay]) + " (" + units + ")");
  spec.equal_aspect = true;
  spec.width = 520;
  spec.height = 420;
  spec.segment_colour = "#222";
  spec.segment_width = 1.8;
  for (const auto& [a, b] : view.loop_edges) spec.segments.push_back({{centres[a](ax), centres[a](ay)}, {centres[b](ax), centres[b](ay)}});
  std::vector<PlotSeries> series;
  for (int c = 0; c < view.chunks; ++c) {
    PlotSeries s;
    // Two legend rows (first and last chunk); the colour bar below names the rest.
    if (c == 0 || c == view.chunks - 1) s.label = "chunk " + std::to_string(c);
    s.colour = ChunkColour(c, view.chunks);
    s.marker = "circle";
    for (int k : view.centres_of_chunk[c]) s.x.push_back(centres[k](ax)), s.y.push_back(centres[k](ay));
    series.push_back(std::move(s));
  }
  o << "<div class='row'>" << LinePlot(spec, series);
  // Each join's median residual, relative to the depth of the shared frames.
  PlotSeries res{"join to the previous chunk", {}, {}, "#d62728", true, "circle", ""};
  for (const auto& c : graph.value("chunks", nlohmann::json::array()))
    if (c.contains("fit_to_previous")) {
      res.x.push_back(c.value("index", 0));
      res.y.push_back(100 * c["fit_to_previous"].value("median_residual_rel", 0.0));
    }
  o << LinePlot(MakeSpec("Chunk joins", "chunk (index)", "median residual (% of depth)"), {res}) << "</div>";
  if (view.chunks > 1) o << ColourBar(0, view.chunks - 1, "chunk (index)");
  const auto loops = graph.value("loops", nlohmann::json::array());
  if (!loops.empty()) {
    o << "<table class='loops'><tr><th>frames</th><th>chunks</th><th>similarity</th><th>verdict</th></tr>";
    for (const auto& l : loops) {
      const auto ch = l.value("chunks", std::vector<int>{});
      o << "<tr>" << Cell(l.value("frame_i", std::string()) + " – " + l.value("frame_j", std::string()))
        << Cell(ch.size() == 2 ? std::to_string(ch[0]) + " – " + std::to_string(ch[1]) : "") << Cell(FormatNumber(l.value("similarity", 0.0)))
        << Cell(l.value("accepted", false) ? "accepted" : "rejected: " + l.value("reason", std::string())) << "</tr>";
    }
    o << "</table>";
  }
  return o.str();
}

}  // namespace dage
