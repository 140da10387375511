// Nearest-neighbour queries as the fuse and eval stages make them (one query per point from an
// OpenMP loop): PCL's KdTreeFLANN::nearestKSearch, as NearestNeighbours called it before,
// against NearestNeighbours now (the same FLANN tree through findNeighbors), in one run.
//   build/bench/nn_bench [points] [repeats]
#include <omp.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>

#include "fusion/cloud_ops.h"

int main(int argc, char** argv) {
  const int n = argc > 1 ? std::atoi(argv[1]) : 500000, repeats = argc > 2 ? std::atoi(argv[2]) : 3;
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Eigen::Vector3f> pts(n), queries(n);
  for (auto& p : pts) p = {u(rng), u(rng), 0.1f * u(rng)};
  for (auto& q : queries) q = {u(rng), u(rng), 0.1f * u(rng)};
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(n);
  for (int i = 0; i < n; ++i) (*cloud)[i].getVector3fMap() = pts[i];
  pcl::KdTreeFLANN<pcl::PointXYZ> pcl_tree;
  pcl_tree.setInputCloud(cloud);
  const dage::NearestNeighbours nn(pts);
  std::vector<float> d_pcl(n), d_new(n);
  std::printf("%d points, %d queries, %d threads\n", n, n, omp_get_max_threads());
  for (int r = 0; r < repeats; ++r) {
    auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) {
      pcl::PointXYZ p;
      p.getVector3fMap() = queries[i];
      std::vector<int> idx(1);
      std::vector<float> d2(1);
      pcl_tree.nearestKSearch(p, 1, idx, d2);
      d_pcl[i] = std::sqrt(d2[0]);
    }
    auto t1 = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(static)
    for (int i = 0; i < n; ++i) nn.Nearest(queries[i], &d_new[i]);
    auto t2 = std::chrono::steady_clock::now();
    int differ = 0;
    for (int i = 0; i < n; ++i) differ += d_pcl[i] != d_new[i];
    std::printf("round %d: PCL nearestKSearch %.3f s, NearestNeighbours::Nearest %.3f s (x%.1f), %d distances differ\n", r,
                std::chrono::duration<double>(t1 - t0).count(), std::chrono::duration<double>(t2 - t1).count(),
                std::chrono::duration<double>(t1 - t0).count() / std::chrono::duration<double>(t2 - t1).count(), differ);
  }
  return 0;
}
