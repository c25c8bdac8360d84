fusion:
  voxel_size: 0.02
  truncation: 0.06
pgo:
  robust: none
unknown: 1
