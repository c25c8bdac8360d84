robots:
  - {id: 0, sequence: seq, camera: {width: 4, height: 3, fx: 1, fy: 1, cx: 0, cy: 0, depth_scale: 5000}}
