"""Offline and online SLAM on recorded ExploreNav episodes.

The paper trusts learning to absorb odometry drift and does no non-linear
optimisation; this package measures what that costs:

- frames: the recorded-frames format of one episode (`frames.npz`,
  FrameRecorder, load_frames);
- cloud: depth frames to open3d point clouds (the camera conventions);
- reconstruct: world point cloud, optional TSDF mesh and 2D map, scored
  against the house (`reconstruct`);
- closures: keyframes and the loop-closure search (candidate pairs, ICP,
  acceptance gates; `ClosureSearch`);
- posegraph: a gtsam Pose2 factor graph over odometry and those closures
  (`PoseGraph`, `optimize`, `optimize_to_files`);
- agent: FrontierAgent on a map rebuilt from pose-graph-optimised poses
  (`PoseGraphFrontierAgent`, baseline "frontier_pg");

The measurement of what skipping the pose graph costs (reconstruct the
episodes of an evaluation recorded with --save-frames from true /
dead-reckoned / optimised poses, summarise) runs these on benchmark episodes,
so it is a task: explorenav.tasks.slam_study, `explorenav map study`.

Every reader takes an episode as a frames .npz file, a rollout folder (or
its summary.json), or an eval episode JSON (frames beside it as
epNNN.frames.npz). open3d and gtsam are imported by the modules that need
them, not here.
"""
