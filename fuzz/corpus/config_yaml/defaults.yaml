# multimesh run: the effective configuration (load it back with --config)
frontend:
  odometry: auto  # auto | dataset | rgbd
  loop_closures: auto  # auto | dataset | detect | both
  tracking_max_width: 320  # pixels; wider frames are averaged down for tracking
  tracking_photometric: true  # add the intensity term to the point-to-plane one
  tracking_photometric_all_directions: true  # false for colour not registered to depth: colour only where geometry is degenerate
  tracking_colour_test: true  # measure whether colour agrees with depth and, if not, use it only where geometry is degenerate
  tracking_model: false  # track against a TSDF of the segment's frames (frame to model), not the keyframe alone
  tracking_model_voxel: 0.01  # metres; the model's voxel
  keyframe_interval: 0.33  # seconds between loop-detection keyframes
  keyframe_features: 1000  # ORB features detected per keyframe
  loop_candidates: 5  # place-recognition candidates verified per keyframe
  loop_min_inliers: 15  # feature matches that must agree on a closure's motion
  loop_min_time_gap: 3.0  # seconds within which one robot's keyframes are not paired
fusion:
  voxel_size: 0.01  # metres
  truncation: 0.04  # metres; distances clamped to +-truncation
  max_weight: 10000.0  # cap of the accumulated weight
  min_depth: 0.1  # metres; nearer measurements are ignored (depth 0 is always missing)
  max_depth: 4.0  # metres; farther measurements are ignored
  weighting: constant  # constant | inverse_square_depth
  distance: point_to_plane  # point_to_plane | projective
  grazing_weight: true  # weigh a measurement by the cosine between its ray and the surface normal
  carve_free_space: false  # also update voxels farther than the truncation in front of the surface
  integrate_color: true  # fuse colour too
  bound_behind_band: true  # a pixel updates voxels behind its surface only as deep as its surface visibly extends sideways
  min_behind_band_voxels: 0.25  # voxels; the least depth behind the surface with bound_behind_band
  block_search_stride: 8  # side in pixels of the block-search tiles
  pixel_step: 0  # fuse every k-th pixel of each row and column; 0: the largest k at which a voxel at max_depth spans two kept pixels
  every: 1  # fuse one depth frame in `every`
  max_frames: 0  # per robot; 0 = all
  min_weight: 0.0  # marching cubes skips voxels of lower weight
  submap_length: 1.0  # metres of odometry path per sub-map of the odometry-frame maps; 0 = one map
keyframes:
  stride: 0  # if > 0, every stride-th frame (thresholds ignored)
  min_translation: 0.25  # metres moved since the last keyframe
  min_rotation: 0.26  # radians turned since the last keyframe
pose_graph:
  odometry_translation_sigma: 0.002  # metres
  odometry_translation_sigma_per_sqrt_m: 0.02  # metres per sqrt(metre of path)
  odometry_rotation_sigma: 0.002  # radians
  odometry_rotation_sigma_per_sqrt_m: 0.02  # radians per sqrt(metre of path)
  loop_translation_sigma: 0.005  # metres
  loop_rotation_sigma: 0.005  # radians
closure_refinement:
  enabled: true  # re-measure the kept loop closures by ICP between their depth frames
  min_overlap: 0.3  # share of the source frame paired
  min_conditioning: 0.001  # least ICP conditioning (all six directions held)
  max_translation_change: 0.05  # metres; a larger change keeps the closure as measured
  max_rotation_change_deg: 3.0  # degrees
  max_mean_change_chi2: 6.0  # use the refinements only if they agree with the closures' noise on average
  sample_size: 64  # closures registered first; the rest are skipped if these clearly disagree
  translation_sigma: 0.003  # metres; refined closures
  rotation_sigma: 0.002  # radians; refined closures
  icp_max_width: 320  # pixels; wider frames are halved first
  icp_max_iterations: 30
  icp_final_gate: 0.03  # metres; pairing distance at the end
robust_init:
  max_rotation_deg: 30.0  # TLS bound on a pair's candidate rotations (eq. 4-6)
  max_translation_fraction: 0.2  # TLS bound on candidate translations, fraction of the largest trajectory's diameter
  min_inliers: 3  # closures a pair needs to be used
pgo:
  robust: gnc  # gnc | none
  init: chordal  # chordal | vertices | odometry
  inlier_probability: 0.9999  # TLS threshold c^2 = chi2inv(p, 6)
  gnc_mu_factor: 1.4  # mu *= factor per GNC step
  gnc_max_iterations: 100  # GNC steps at most
  gnc_relative_cost_tolerance: 1e-05
  gnc_weight_tolerance: 1e-04
  max_iterations: 200  # Levenberg-Marquardt, final solve
  max_iterations_per_gnc_step: 3
deformation:
  node_grid: 0.5  # metres; vertex-clustering grid of nodes
  k: 4  # nodes per vertex (eq. 12-13)
  node_rotations: true  # give nodes a rotation too
  anchor_weight: 10000.0  # eq. 11 keyframe anchor
  rigidity_weight: 1.0  # eq. 11 node-node term
  observation_weight: 1.0  # eq. 11 keyframe-node term
  min_depth: 0.1  # metres; keyframe visibility
  max_depth: 5.0  # metres; keyframe visibility
  visibility_downsample: 8  # pixels per cell
  max_iterations: 100  # Levenberg-Marquardt
merge:
  voxel_size: 0.0  # metres; the merged map's voxels, 0 = fusion.voxel_size
  view_every: 10  # one virtual view of each corrected sub-map per this many frames
render:
  enabled: true  # consistency images and overviews
  stats_every: 10  # frames between residual samples
  images_per_robot: 3  # consistency images (before above after) per robot
  overview_width: 1024  # pixels
  overview_height: 768  # pixels
  overview_views: 2  # orbit views (plus top-down)
output:
  ply: true  # write meshes as PLY
  obj: false  # also write merged.obj
  robot_meshes: false  # also write robots/<id>/mesh_odometry and mesh_corrected
  keep_stages: false  # keep OUT/stages/ (what --resume reuses) after a run that succeeded
evaluation:
  groundtruth_fusion: true  # fuse with true poses as the reference (needs ground truth)
  completeness_threshold: 0.05  # metres
  sample_spacing: 0.01  # metres between surface samples
  samples: 200000  # at most this many surface samples per map
reintegrate: false  # re-fuse with optimised poses (reference)
threads: 0  # 0 = every core
