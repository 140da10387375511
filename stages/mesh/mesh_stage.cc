#include "stages/mesh/mesh_stage.h"

#include "base/json_file.h"
#include "export/ply_io.h"
#include "export/prediction_io.h"
#include "stages/mesh/mesh.h"

namespace dage {
namespace {

class MeshStage : public Stage {
 public:
  explicit MeshStage(MeshOptions& o) : o_(o) {}
  std::string Name() const override { return "mesh"; }
  int AlgorithmVersion() const override { return 3; }  // 2: Poisson mesher on insertion-ordered handles; 3: the Poisson function too (creation-order arena)
  std::vector<OptionSection> Options() override { return {MakeSection("Mesh", "mesh", o_)}; }
  bool Enabled() const override { return o_.method != "none"; }
  void Run(const StageContext& ctx) override {
    TriangleMesh mesh;
    MeshReport mr;
    if (o_.method == "grid") {
      mesh = GridMesh(ReadPrediction(ctx.prediction_dir), o_.grid_max_rel_depth_jump);
    } else {
      const PointCloud cloud = ReadPlyCloud(ctx.StageDir("fuse") + "/cloud.ply");
      mesh = ReconstructSurface(cloud, o_, &mr);
    }
    WritePly(ctx.out_dir + "/mesh.ply", mesh);
    if (o_.obj) WriteObj(ctx.out_dir + "/mesh.obj", mesh);
    WriteJsonFile(ctx.out_dir + "/report.json", {{"method", o_.method}, {"vertices", mesh.vertices.size()}, {"faces", mesh.faces.size()},
                                                 {"faces_removed_far", mr.faces_removed_far}, {"faces_removed_long", mr.faces_removed_long},
                                                 {"components_removed", mr.components_removed}, {"spacing", mr.spacing}});
  }

 private:
  MeshOptions& o_;
};

}  // namespace

std::unique_ptr<Stage> MakeMeshStage(MeshOptions& options) { return std::make_unique<MeshStage>(options); }

}  // namespace dage
