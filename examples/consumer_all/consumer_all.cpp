// One call into each component: a rig and a datagram round trip (io), a server fed that datagram
// through its engine (server, fusion from core), a skeleton-based calibration and a point cloud
// made from a depth image and downsampled (calib). Prints "every component: ok" when all agree.
#include <mvmocap/mvmocap.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

namespace {
bool check(bool ok, const char* what) {
  std::printf("%-44s %s\n", what, ok ? "ok" : "FAILED");
  return ok;
}
}  // namespace

int main() {
  const mvmocap::SkeletonModel model = mvmocap::kinect_v2();
  const int n = model.num_joints();
  bool ok = true;

  // io: a rig through its JSON form; a frame through the wire format.
  mvmocap::Rig rig;
  rig.reference = 0;
  rig.sensors[0] = mvmocap::Transform();
  const mvmocap::Rig back = mvmocap::Rig::from_json(rig.to_json());
  ok &= check(back.pose(0) != nullptr && back.pose(1) == nullptr, "io: rig JSON round trip");
  mvmocap::Frame frame;
  frame.sensor_id = 0;
  frame.timestamp_us = 1000;
  frame.joints = n;
  frame.body_ids = {7};
  frame.states.assign(n, 2);
  for (int j = 0; j < n; ++j)
    for (int c = 0; c < 3; ++c) frame.positions.push_back(0.05 * j + c);
  const std::vector<std::uint8_t> datagram = mvmocap::encode_frame(frame);
  const mvmocap::Frame decoded = mvmocap::decode_frame(datagram.data(), datagram.size());
  ok &= check(decoded.joints == n && std::abs(decoded.positions[3 * 4] - 0.2) < 1e-6, "io: datagram round trip");

  // server: the datagram through the engine (no socket), fused with the rig's one sensor.
  mvmocap::ServerSettings settings;
  settings.apply("method", "average");
  mvmocap::ServerOptions options = settings.resolve();
  options.rig = rig;
  mvmocap::Engine engine(options);
  // (a frame that completes its instant is fused at once; flush fuses what still waits)
  const mvmocap::EngineOutput in = engine.receive(datagram.data(), datagram.size(), 1000);
  std::vector<mvmocap::Frame> fused;
  for (const auto& f : in.fused) fused.push_back(f.frame);
  for (const auto& f : engine.flush(2000).fused) fused.push_back(f.frame);
  ok &= check(in.accepted && fused.size() == 1 && fused[0].bodies() == 1, "server: one datagram in, one fused body out");

  // calib: sensor b sees a moving person 1 m to the side of sensor a; the fit finds that.
  const int frames = 20;
  std::vector<double> pa(frames * n * 3), pb(frames * n * 3);
  std::vector<std::uint8_t> sa(frames * n, 2), sb(frames * n, 2);
  for (int f = 0; f < frames; ++f)
    for (int j = 0; j < n; ++j) {
      const std::size_t i = (static_cast<std::size_t>(f) * n + j) * 3;
      pa[i] = 0.3 * std::sin(0.4 * f + j), pa[i + 1] = 0.07 * j, pa[i + 2] = 2.0 + 0.2 * std::cos(0.3 * f * j);
      pb[i] = pa[i] - 1.0, pb[i + 1] = pa[i + 1], pb[i + 2] = pa[i + 2];
    }
  const mvmocap::SkeletonCalibration cal =
      mvmocap::calibrate_from_skeletons(pa.data(), sa.data(), pb.data(), sb.data(), frames, n);
  ok &= check(std::abs(cal.fit.transform.translation().x() - 1.0) < 1e-6, "calib: calibration from skeletons");
  const int w = 64, h = 48;
  std::vector<std::uint16_t> depth(w * h, 2000);
  const mvmocap::Points3 cloud = mvmocap::depth_to_points(depth.data(), w, h, {50, 50, 31.5, 23.5});
  const mvmocap::Points3 coarse = mvmocap::voxel_downsample(cloud, 0.1);
  ok &= check(cloud.rows() == w * h && coarse.rows() > 0 && coarse.rows() < cloud.rows(),
              "calib: depth image to a downsampled cloud");

  std::printf("every component: %s\n", ok ? "ok" : "FAILED");
  return ok ? 0 : 1;
}
