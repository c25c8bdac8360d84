# 7-Scenes style
name: sevenscenes_1000
camera:
  width: 640
  height: 480
  fx: 585.0
  fy: 585.0
  cx: 320.0
  cy: 240.0
  depth_scale: 1000.0
robots:
  - id: "0"
    sequence: seq
    groundtruth: gt.txt
