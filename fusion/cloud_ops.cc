#include "fusion/cloud_ops.h"

#include "scene/voxel_cell.h"

#include <pcl/features/normal_3d_omp.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <flann/flann.hpp>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_point_to_plane_lls.h>

#include <algorithm>
#include <memory>
#include <cmath>
#include <random>
#include <unordered_map>

namespace dage {

// FLANN's single kd-tree (PCL's KdTreeFLANN uses the same tree, leaf size 15), queried through
// findNeighbors directly: FLANN's knnSearch opens an OpenMP region and allocates per call, which
// costs more than the search itself when called per point from the callers' parallel loops.
struct NearestNeighbours::Impl {
  std::vector<float> data;
  std::unique_ptr<flann::KDTreeSingleIndex<flann::L2_Simple<float>>> tree;
  flann::SearchParams params{-1, 0.0f, true};
};

NearestNeighbours::NearestNeighbours(const std::vector<Eigen::Vector3f>& points) : impl_(new Impl) {
  impl_->data.resize(3 * points.size());
  for (size_t i = 0; i < points.size(); ++i)
    for (int k = 0; k < 3; ++k) impl_->data[3 * i + k] = points[i](k);
  if (points.empty()) return;
  const flann::Matrix<float> m(impl_->data.data(), points.size(), 3);
  impl_->tree = std::make_unique<flann::KDTreeSingleIndex<flann::L2_Simple<float>>>(m, flann::KDTreeSingleIndexParams(15));
  impl_->tree->buildIndex();
}
NearestNeighbours::~NearestNeighbours() { delete impl_; }

int NearestNeighbours::Nearest(const Eigen::Vector3f& q, float* dist) const {
  if (!impl_->tree) return -1;
  flann::KNNSimpleResultSet<float> rs(1);
  impl_->tree->findNeighbors(rs, q.data(), impl_->params);
  if (rs.size() < 1) return -1;
  size_t idx;
  float d2;
  rs.copy(&idx, &d2, 1, true);
  if (dist) *dist = std::sqrt(d2);
  return int(idx);
}

std::vector<int> NearestNeighbours::KNearest(const Eigen::Vector3f& q, int k) const {
  std::vector<int> out;
  if (!impl_->tree || k <= 0) return out;
  flann::KNNSimpleResultSet<float> rs(k);
  impl_->tree->findNeighbors(rs, q.data(), impl_->params);
  const size_t n = std::min<size_t>(rs.size(), size_t(k));
  std::vector<size_t> idx(n);
  std::vector<float> d2(n);
  rs.copy(idx.data(), d2.data(), n, true);
  out.assign(idx.begin(), idx.end());
  return out;
}

int NearestNeighbours::CountWithin(const Eigen::Vector3f& q, float radius, int max_count) const {
  if (!impl_->tree) return 0;
  if (max_count > 0) {
    // The closest max_count points, then how many of them lie inside (as PCL's max_nn).
    flann::KNNRadiusResultSet<float> rs(radius * radius, size_t(max_count));
    impl_->tree->findNeighbors(rs, q.data(), impl_->params);
    return int(std::min<size_t>(rs.size(), size_t(max_count)));
  }
  flann::CountRadiusResultSet<float> rs(radius * radius);
  impl_->tree->findNeighbors(rs, q.data(), impl_->params);
  return int(rs.size());
}

std::vector<int> NearestNeighbours::Within(const Eigen::Vector3f& q, float radius) const {
  std::vector<int> out;
  if (!impl_->tree) return out;
  flann::RadiusResultSet<float> rs(radius * radius);
  impl_->tree->findNeighbors(rs, q.data(), impl_->params);
  std::vector<size_t> idx(rs.size());
  std::vector<float> d2(rs.size());
  rs.copy(idx.data(), d2.data(), idx.size(), true);
  out.assign(idx.begin(), idx.end());
  return out;
}

// Own voxel grid (hash of integer cells): PCL's VoxelGrid refuses grids whose cell count
// overflows 32 bits, which fine voxels on a large scene hit.
PointCloud VoxelDownsample(const PointCloud& in, double voxel) {
  if (voxel <= 0 || in.size() == 0) return in;
  struct Acc {
    Eigen::Vector3d p = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero(), c = Eigen::Vector3d::Zero();
    double conf = 0;
    int count = 0;
    size_t order = 0;
  };
  std::unordered_map<VoxelCell, Acc, VoxelCellHash> cells;
  cells.reserve(in.size() / 2);
  const double inv = 1.0 / voxel;
  for (size_t i = 0; i < in.size(); ++i) {
    const Eigen::Vector3f& x = in.points[i];
    const VoxelCell key = VoxelCell::Of(x.x(), x.y(), x.z(), inv);
    auto [it, inserted] = cells.try_emplace(key);
    Acc& a = it->second;
    if (inserted) a.order = i;
    a.p += x.cast<double>();
    if (in.HasNormals()) a.n += in.normals[i].cast<double>();
    if (in.HasColors()) a.c += Eigen::Vector3d(in.colors[i][0], in.colors[i][1], in.colors[i][2]);
    if (in.confidence.size() == in.size()) a.conf += in.confidence[i];
    a.count++;
  }
  // Output in first-seen order so results do not depend on hash iteration order.
  std::vector<const Acc*> accs;
  accs.reserve(cells.size());
  for (const auto& [k, a] : cells) accs.push_back(&a);
  std::sort(accs.begin(), accs.end(), [](const Acc* a, const Acc* b) { return a->order < b->order; });
  PointCloud out;
  for (const Acc* a : accs) {
    out.points.push_back((a->p / a->count).cast<float>());
    if (in.HasNormals()) {
      Eigen::Vector3d n = a->n;
      if (n.norm() > 1e-12) n.normalize();
      out.normals.push_back(n.cast<float>());
    }
    if (in.HasColors()) {
      const Eigen::Vector3d c = a->c / a->count;
      out.colors.push_back({uint8_t(std::lround(c.x())), uint8_t(std::lround(c.y())), uint8_t(std::lround(c.z()))});
    }
    if (in.confidence.size() == in.size()) out.confidence.push_back(float(a->conf / a->count));
  }
  return out;
}

PointCloud RemoveStatisticalOutliers(const PointCloud& in, int k, double std_mul) {
  if (std_mul <= 0 || in.size() <= size_t(k) + 1) return in;
  pcl::PointCloud<pcl::PointXYZ>::Ptr c(new pcl::PointCloud<pcl::PointXYZ>);
  c->resize(in.size());
  for (size_t i = 0; i < in.size(); ++i) (*c)[i].getVector3fMap() = in.points[i];
  pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
  sor.setInputCloud(c);
  sor.setMeanK(k);
  sor.setStddevMulThresh(std_mul);
  pcl::Indices keep;
  sor.filter(keep);
  PointCloud out;
  for (int i : keep) {
    out.points.push_back(in.points[i]);
    if (in.HasNormals()) out.normals.push_back(in.normals[i]);
    if (in.HasColors()) out.colors.push_back(in.colors[i]);
    if (in.confidence.size() == in.size()) out.confidence.push_back(in.confidence[i]);
  }
  return out;
}

void EstimateNormals(PointCloud& cloud, int k, const std::vector<Eigen::Vector3f>* viewpoints) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr c(new pcl::PointCloud<pcl::PointXYZ>);
  c->resize(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) (*c)[i].getVector3fMap() = cloud.points[i];
  pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> ne;
  ne.setInputCloud(c);
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  ne.setSearchMethod(tree);
  ne.setKSearch(k);
  pcl::PointCloud<pcl::Normal> normals;
  ne.compute(normals);
  const std::vector<Eigen::Vector3f> old = cloud.normals;
  cloud.normals.resize(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    Eigen::Vector3f n = normals[i].getNormalVector3fMap();
    if (!n.allFinite() || n.norm() < 0.5f) n = old.size() == cloud.size() ? old[i] : Eigen::Vector3f(0, 0, 1);
    if (viewpoints && viewpoints->size() == cloud.size()) {
      if (n.dot((*viewpoints)[i] - cloud.points[i]) < 0) n = -n;
    } else if (old.size() == cloud.size() && n.dot(old[i]) < 0) {
      n = -n;
    }
    cloud.normals[i] = n;
  }
}

Sim3 IcpPointToPlane(const PointCloud& src, const PointCloud& dst, double max_corr, int max_iterations, bool* converged) {
  using PN = pcl::PointNormal;
  pcl::PointCloud<PN>::Ptr s(new pcl::PointCloud<PN>), d(new pcl::PointCloud<PN>);
  auto fill = [](const PointCloud& in, pcl::PointCloud<PN>& out) {
    out.resize(in.size());
    for (size_t i = 0; i < in.size(); ++i) {
      out[i].getVector3fMap() = in.points[i];
      out[i].getNormalVector3fMap() = in.HasNormals() ? in.normals[i] : Eigen::Vector3f(0, 0, 1);
    }
  };
  fill(src, *s);
  fill(dst, *d);
  pcl::IterativeClosestPointWithNormals<PN, PN> icp;
  icp.setInputSource(s);
  icp.setInputTarget(d);
  icp.setMaxCorrespondenceDistance(max_corr);
  icp.setMaximumIterations(max_iterations);
  icp.setTransformationEpsilon(1e-10);
  icp.setEuclideanFitnessEpsilon(1e-12);
  pcl::PointCloud<PN> aligned;
  icp.align(aligned);
  if (converged) *converged = icp.hasConverged();
  const Eigen::Matrix4f m = icp.getFinalTransformation();
  Sim3 T;
  T.R = m.topLeftCorner<3, 3>().cast<double>();
  T.t = m.topRightCorner<3, 1>().cast<double>();
  return T;
}

Sim3 IcpPointToPoint(const std::vector<Eigen::Vector3d>& src, const std::vector<Eigen::Vector3d>& dst, double max_corr, int max_iterations,
                     bool with_scale) {
  std::vector<Eigen::Vector3f> d(dst.size());
  for (size_t i = 0; i < dst.size(); ++i) d[i] = dst[i].cast<float>();
  NearestNeighbours nn(d);
  Sim3 T;
  std::vector<int> corr(src.size());
  for (int it = 0; it < max_iterations; ++it) {
    // Correspondences in parallel (the searches are independent), then gathered in order.
#pragma omp parallel for schedule(static)
    for (long i = 0; i < long(src.size()); ++i) {
      float dist;
      const int j = nn.Nearest(T(src[i]).cast<float>(), &dist);
      corr[i] = j >= 0 && dist <= max_corr ? j : -1;
    }
    std::vector<Eigen::Vector3d> a, b;
    for (size_t i = 0; i < src.size(); ++i)
      if (corr[i] >= 0) {
        a.push_back(src[i]);
        b.push_back(dst[corr[i]]);
      }
    if (a.size() < 3) break;
    const Sim3 next = Umeyama(a, b, with_scale);
    const double change = (next.R - T.R).norm() + (next.t - T.t).norm() + std::abs(next.s - T.s);
    T = next;
    if (change < 1e-9) break;
  }
  return T;
}

double MeanSpacing(const std::vector<Eigen::Vector3f>& pts, int samples) {
  if (pts.size() < 2) return 0;
  NearestNeighbours nn(pts);
  const size_t step = std::max<size_t>(1, pts.size() / samples);
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < pts.size(); i += step) {
    auto idx = nn.KNearest(pts[i], 2);
    if (idx.size() < 2) continue;
    sum += (pts[idx[1]] - pts[i]).norm();
    ++n;
  }
  return n ? sum / n : 0;
}

double BoundingDiagonal(const std::vector<Eigen::Vector3f>& pts) {
  if (pts.empty()) return 0;
  Eigen::Vector3f lo = pts[0], hi = pts[0];
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return (hi - lo).norm();
}

}  // namespace dage
