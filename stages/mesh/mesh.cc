// The only translation unit that includes CGAL (slow to compile): surface reconstruction and
// its cleanup.
#include "stages/mesh/mesh.h"
// Before any CGAL header: it sets CGAL_ALLOCATOR.
#include "stages/mesh/creation_order_arena.h"

#include <CGAL/Advancing_front_surface_reconstruction.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Scale_space_reconstruction_3/Advancing_front_mesher.h>
#include <CGAL/Scale_space_reconstruction_3/Jet_smoother.h>
#include <CGAL/Scale_space_surface_reconstruction_3.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Random.h>
#include <CGAL/IO/facets_in_complex_2_to_triangle_mesh.h>
#include <CGAL/Implicit_surface_3.h>
#include <CGAL/Poisson_reconstruction_function.h>
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Delaunay_triangulation_cell_base_with_circumcenter_3.h>
#include <CGAL/Robust_circumcenter_traits_3.h>
#include <CGAL/Surface_mesh_cell_base_3.h>
#include <CGAL/Surface_mesh_vertex_base_3.h>
#include <CGAL/make_surface_mesh.h>
#include <CGAL/property_map.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <numeric>
#include <set>

#include "fusion/cloud_ops.h"
#include "base/error.h"

namespace dage {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point3 = Kernel::Point_3;
using Vector3 = Kernel::Vector_3;
using PointNormal = std::pair<Point3, Vector3>;
using SurfaceMesh = CGAL::Surface_mesh<Point3>;

TriangleMesh FromSurfaceMesh(const SurfaceMesh& sm) {
  TriangleMesh m;
  std::vector<int> remap(sm.number_of_vertices() + sm.number_of_removed_vertices(), -1);
  for (auto v : sm.vertices()) {
    remap[v.idx()] = int(m.vertices.size());
    const Point3& p = sm.point(v);
    m.vertices.emplace_back(float(p.x()), float(p.y()), float(p.z()));
  }
  for (auto f : sm.faces()) {
    std::array<int, 3> tri{};
    int k = 0;
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
      if (k < 3) tri[k] = remap[v.idx()];
      ++k;
    }
    if (k == 3) m.faces.push_back(tri);
  }
  return m;
}

// A vertex or cell base with an insertion counter. CGAL's containers then order and hash handles
// by insertion order instead of by address (as Mesh_3 does): the surface mesher keeps its
// refinement queues and facet sets ordered by handles, so with addresses the same input gives
// another mesh whenever the process's heap is laid out differently (a resumed run, another
// build), and a resumed run would not reproduce an uninterrupted one.
template <class Base>
struct WithTimestamp : Base {
  using Base::Base;
  using Has_timestamp = CGAL::Tag_true;
  template <class Tds>
  struct Rebind_TDS {
    using Other = WithTimestamp<typename Base::template Rebind_TDS<Tds>::Other>;
  };
  std::size_t time_stamp() const { return time_stamp_; }
  void set_time_stamp(const std::size_t& ts) { time_stamp_ = ts; }

 private:
  std::size_t time_stamp_ = std::size_t(-1);
};

// CGAL's Poisson reconstruction (the steps of poisson_surface_reconstruction_delaunay, spelled
// out so each can be logged): the implicit function on a refined Delaunay mesh, then the
// surface mesher on its zero level set inside a sphere around an inner point.
bool PoissonSurface(const std::vector<PointNormal>& pts, double spacing, const MeshOptions& opt, SurfaceMesh* out) {
  // First, so it outlives every CGAL container below (see creation_order_arena.h). Address
  // space only: pages are committed as the containers grow.
  const CreationOrderArena arena(std::size_t(64) << 30);
  if (!arena.Active()) spdlog::debug("mesh: no address space for the creation-order arena; handle order follows malloc");
  using Function = CGAL::Poisson_reconstruction_function<Kernel>;
  using Traits = CGAL::Robust_circumcenter_traits_3<Kernel>;
  using Vb = WithTimestamp<CGAL::Surface_mesh_vertex_base_3<Traits>>;
  using Cb = WithTimestamp<CGAL::Delaunay_triangulation_cell_base_with_circumcenter_3<Traits, CGAL::Surface_mesh_cell_base_3<Traits>>>;
  using Tr = CGAL::Delaunay_triangulation_3<Traits, CGAL::Triangulation_data_structure_3<Vb, Cb>>;
  using C2t3 = CGAL::Surface_mesh_complex_2_in_triangulation_3<Tr>;
  using Surface = CGAL::Implicit_surface_3<Kernel, Function>;
  Function function(pts.begin(), pts.end(), CGAL::First_of_pair_property_map<PointNormal>(), CGAL::Second_of_pair_property_map<PointNormal>());
  if (!function.compute_implicit_function()) return false;
  const Point3 inner = function.get_inner_point();
  const Kernel::Sphere_3 bsphere = function.bounding_sphere();
  const double radius = std::sqrt(CGAL::to_double(bsphere.squared_radius()));
  spdlog::debug("mesh: Poisson function on {} vertices, inner point ({:.17g}, {:.17g}, {:.17g}), f = {:.17g}", function.tr().number_of_vertices(),
                inner.x(), inner.y(), inner.z(), function(inner));
  const double sphere_radius = 5.0 * radius;
  const double dichotomy_error = opt.poisson_sm_distance * spacing / 1000.0;
  Surface surface(function, Kernel::Sphere_3(inner, sphere_radius * sphere_radius), dichotomy_error / sphere_radius);
  CGAL::Surface_mesh_default_criteria_3<Tr> criteria(opt.poisson_sm_angle, opt.poisson_sm_radius * spacing, opt.poisson_sm_distance * spacing);
  Tr tr;
  C2t3 c2t3(tr);
  CGAL::make_surface_mesh(c2t3, surface, criteria, CGAL::Manifold_with_boundary_tag());
  if (tr.number_of_vertices() == 0) return false;
  CGAL::facets_in_complex_2_to_triangle_mesh(c2t3, *out);
  return true;
}

// Keeps the largest connected components, drops faces far from the cloud or with long edges,
// compacts vertices and transfers colours from the nearest cloud point.
TriangleMesh Cleanup(const TriangleMesh& in, const PointCloud& cloud, double spacing, const MeshOptions& opt, MeshReport* rep) {
  NearestNeighbours nn(cloud.points);
  // The Poisson mesher itself makes triangles up to poisson_sm_radius spacings in circumradius
  // on flat parts; cutting those as "long" would punch holes in good surface, so its edge bound
  // is at least twice that radius (bubbles across holes are caught by the distance test).
  // (max_edge_factor 0 still turns the test off.)
  const double edge_factor =
      opt.method == "poisson" && opt.max_edge_factor > 0 ? std::max(opt.max_edge_factor, 2.0 * opt.poisson_sm_radius) : opt.max_edge_factor;
  std::vector<char> keep(in.faces.size(), 1);
  for (size_t f = 0; f < in.faces.size(); ++f) {
    const auto& t = in.faces[f];
    const Eigen::Vector3f a = in.vertices[t[0]], b = in.vertices[t[1]], c = in.vertices[t[2]];
    const float e = std::max({(a - b).norm(), (b - c).norm(), (c - a).norm()});
    if (edge_factor > 0 && e > edge_factor * spacing) { keep[f] = 0; rep->faces_removed_long++; continue; }
    float d = 0;
    const Eigen::Vector3f centroid = (a + b + c) / 3.f;
    float da = 0, db = 0, dc = 0;
    nn.Nearest(centroid, &d);
    nn.Nearest(a, &da); nn.Nearest(b, &db); nn.Nearest(c, &dc);
    if (opt.max_distance_factor > 0 && std::max({d, da, db, dc}) > opt.max_distance_factor * spacing) { keep[f] = 0; rep->faces_removed_far++; }
  }
  // Components over the kept faces (union-find on vertices).
  std::vector<int> parent(in.vertices.size());
  std::iota(parent.begin(), parent.end(), 0);
  std::function<int(int)> find = [&](int x) { while (parent[x] != x) x = parent[x] = parent[parent[x]]; return x; };
  for (size_t f = 0; f < in.faces.size(); ++f) {
    if (!keep[f]) continue;
    const auto& t = in.faces[f];
    for (int k = 1; k < 3; ++k) {
      const int a = find(t[0]), b = find(t[k]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  if (opt.keep_components > 0) {
    std::map<int, size_t> size;
    for (size_t f = 0; f < in.faces.size(); ++f)
      if (keep[f]) size[find(in.faces[f][0])]++;
    std::vector<std::pair<size_t, int>> comps;
    for (auto [root, s] : size) comps.emplace_back(s, root);
    std::sort(comps.rbegin(), comps.rend());
    std::set<int> kept_roots;
    for (size_t k = 0; k < comps.size(); ++k) {
      // Keep the N largest, and any component at least 10 % of the largest (a scene may hold
      // several separate objects).
      if (int(k) < opt.keep_components || comps[k].first * 10 >= comps[0].first) kept_roots.insert(comps[k].second);
      else rep->components_removed++;
    }
    for (size_t f = 0; f < in.faces.size(); ++f)
      if (keep[f] && !kept_roots.count(find(in.faces[f][0]))) keep[f] = 0;
  }
  TriangleMesh out;
  std::vector<int> remap(in.vertices.size(), -1);
  for (size_t f = 0; f < in.faces.size(); ++f) {
    if (!keep[f]) continue;
    std::array<int, 3> t{};
    for (int k = 0; k < 3; ++k) {
      int& r = remap[in.faces[f][k]];
      if (r < 0) {
        r = int(out.vertices.size());
        out.vertices.push_back(in.vertices[in.faces[f][k]]);
      }
      t[k] = r;
    }
    out.faces.push_back(t);
  }
  if (cloud.HasColors()) {
    out.colors.resize(out.vertices.size());
    for (size_t v = 0; v < out.vertices.size(); ++v) {
      float d;
      const int j = nn.Nearest(out.vertices[v], &d);
      out.colors[v] = j >= 0 ? cloud.colors[j] : std::array<uint8_t, 3>{{128, 128, 128}};
    }
  }
  return out;
}

// Vertices in lexicographic order of position, each face rotated to start at its smallest index
// (orientation kept), faces sorted. CGAL's mesher iterates sets ordered by handle addresses, so
// the same surface can come out in another order depending on the process's allocation history;
// this makes the written mesh a function of the surface alone.
void CanonicalOrder(TriangleMesh& m) {
  std::vector<int> order(m.vertices.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = int(i);
  auto key = [&](int i) { return std::array<float, 3>{m.vertices[i].x(), m.vertices[i].y(), m.vertices[i].z()}; };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return key(a) < key(b); });
  std::vector<int> rank(order.size());
  for (size_t r = 0; r < order.size(); ++r) rank[order[r]] = int(r);
  TriangleMesh out;
  for (int i : order) out.vertices.push_back(m.vertices[i]);
  if (m.colors.size() == m.vertices.size())
    for (int i : order) out.colors.push_back(m.colors[i]);
  if (m.normals.size() == m.vertices.size())
    for (int i : order) out.normals.push_back(m.normals[i]);
  for (auto f : m.faces) {
    for (auto& v : f) v = rank[v];
    while (f[0] > f[1] || f[0] > f[2]) f = {f[1], f[2], f[0]};
    out.faces.push_back(f);
  }
  std::sort(out.faces.begin(), out.faces.end());
  m = std::move(out);
}


// At most max_points points (0: all) by voxel-grid averaging, the voxel grown until it fits
// (on a surface the count falls with the voxel's area).
PointCloud ThinForPoisson(const PointCloud& cloud, double spacing, int max_points) {
  if (max_points <= 0 || cloud.size() <= size_t(max_points)) return cloud;
  double voxel = spacing * std::sqrt(double(cloud.size()) / max_points);
  PointCloud thin = VoxelDownsample(cloud, voxel);
  while (thin.size() > size_t(max_points)) {
    voxel *= 1.15;
    thin = VoxelDownsample(cloud, voxel);
  }
  return thin;
}

}  // namespace

TriangleMesh ReconstructSurface(const PointCloud& cloud_in, const MeshOptions& opt, MeshReport* report) {
  MeshReport rep;
  if (cloud_in.size() < 100) Fail("", "the fused cloud has only " + std::to_string(cloud_in.size()) + " points, too few to mesh", "fuse more frames or lower --conf");
  // CGAL's default random generator (seeded from the clock) and std::rand() (its spatial sort's
  // shuffles; its state depends on what ran before in the process) are fixed so the same cloud
  // gives the same mesh on every run, and a resumed run reproduces an uninterrupted one.
  CGAL::get_default_random() = CGAL::Random(0);
  std::srand(1);
  PointCloud cloud = cloud_in;
  if (!cloud.HasNormals() && opt.method == "poisson") EstimateNormals(cloud, 20, nullptr);
  const double spacing = MeanSpacing(cloud.points);
  rep.spacing = spacing;
  TriangleMesh raw;
  if (opt.method == "poisson") {
    // CGAL's Poisson solve grows with the number of input points, while the output's resolution
    // is set by the spacing passed to it: a dense cloud is thinned on a voxel grid first, and the
    // mesher keeps the original spacing, so the triangles are as fine as without thinning.
    const PointCloud thin = ThinForPoisson(cloud, spacing, opt.poisson_max_points);
    if (thin.size() < cloud.size()) spdlog::debug("mesh: Poisson input thinned from {} to {} points", cloud.size(), thin.size());
    std::vector<PointNormal> pts;
    pts.reserve(thin.size());
    for (size_t i = 0; i < thin.size(); ++i) {
      const auto& p = thin.points[i];
      const auto& nrm = thin.normals[i];
      pts.emplace_back(Point3(p.x(), p.y(), p.z()), Vector3(nrm.x(), nrm.y(), nrm.z()));
    }
    SurfaceMesh sm;
    bool ok = false;
    std::string why;
    // CGAL's surface mesher can trip an assertion on a degenerate start (an initial point lying
    // exactly on an inserted one); a slightly different spacing gives another start.
    for (int attempt = 0; attempt < 3 && !ok; ++attempt) {
      sm.clear();
      CGAL::get_default_random() = CGAL::Random(attempt);
      std::srand(1u + unsigned(attempt));
      try {
        ok = PoissonSurface(pts, spacing * opt.poisson_spacing_factor * (1.0 + 0.13 * attempt), opt, &sm);
      } catch (const CGAL::Failure_exception& e) {
        why = e.what();
        ok = false;
      }
      spdlog::debug("mesh: Poisson attempt {} {} ({} faces){}", attempt + 1, ok ? "succeeded" : "failed", sm.number_of_faces(), ok ? "" : ": " + why);
    }
    if (!ok) Fail("", "Poisson reconstruction failed" + (why.empty() ? std::string(" (normals inconsistent?)") : " (" + why + ")"), "try --mesh advancing-front");
    raw = FromSurfaceMesh(sm);
  } else if (opt.method == "advancing-front") {
    std::vector<Point3> pts;
    for (const auto& p : cloud.points) pts.emplace_back(p.x(), p.y(), p.z());
    std::vector<std::array<std::size_t, 3>> facets;
    // (Its front is a set ordered by (radius, edge address): unlike Poisson, the result can
    // depend on the heap's layout.)
    CGAL::advancing_front_surface_reconstruction(pts.begin(), pts.end(), std::back_inserter(facets));
    for (const auto& p : cloud.points) raw.vertices.push_back(p);
    for (const auto& f : facets) raw.faces.push_back({int(f[0]), int(f[1]), int(f[2])});
  } else if (opt.method == "scale-space") {
    using Reconstruction = CGAL::Scale_space_surface_reconstruction_3<Kernel>;
    std::vector<Point3> pts;
    for (const auto& p : cloud.points) pts.emplace_back(p.x(), p.y(), p.z());
    Reconstruction rec(pts.begin(), pts.end());
    rec.increase_scale(2, CGAL::Scale_space_reconstruction_3::Jet_smoother<Kernel>());
    rec.reconstruct_surface(CGAL::Scale_space_reconstruction_3::Advancing_front_mesher<Kernel>(spacing * 8));
    for (auto it = rec.points_begin(); it != rec.points_end(); ++it) raw.vertices.emplace_back(float(it->x()), float(it->y()), float(it->z()));
    for (auto it = rec.facets_begin(); it != rec.facets_end(); ++it) raw.faces.push_back({int((*it)[0]), int((*it)[1]), int((*it)[2])});
  } else {
    Fail("--mesh", "unknown method '" + opt.method + "'", "use poisson, advancing-front, scale-space or grid");
  }
  TriangleMesh out = Cleanup(raw, cloud, spacing, opt, &rep);
  CanonicalOrder(out);
  rep.vertices = out.vertices.size();
  rep.faces = out.faces.size();
  spdlog::info("mesh: {} raw faces, {} kept ({} far, {} long removed, {} components removed)", raw.faces.size(), out.faces.size(), rep.faces_removed_far,
               rep.faces_removed_long, rep.components_removed);
  if (report) *report = rep;
  return out;
}

}  // namespace dage
