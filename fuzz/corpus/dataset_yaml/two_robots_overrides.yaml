name: demo
camera:
  width: 640
  height: 480
  fx: 585.0
  fy: 585.0
  cx: 320.0
  cy: 240.0
  depth_scale: 1000.0
robots:
  - id: a
    sequence: seq
    odometry: odom.txt
    groundtruth: gt.txt
  - id: b
    sequence: ./seq/
    camera: {fx: 500, fy: 500, width: 320, height: 240}
    extra: 1
loop_closures: loops.txt
ground_truth_mesh: mesh.ply
unknown_key: [1, 2]
