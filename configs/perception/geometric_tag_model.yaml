# Geometric tag model fitted against the rendered OpenCV detector (ids 23, 11, 19).
# Written by: python benchmarks/perception_calibration.py --fit-views 400 --check-views 300
# These are the defaults of EnvConfig.tag_model; edit through overrides, not here.
detection_margin_px: 4.0
min_edge_px:
- 9.513
- 8.623
- 8.985
edge_softness_px:
- 0.883
- 0.702
- 0.691
max_viewing_angle_rad:
- 1.0487
- 1.0672
- 0.9839
pixel_noise_px: 0.4
lateral_noise_gain:
- 0.136
- 0.0913
- 0.2201
depth_noise_gain:
- 0.0401
- 0.0415
- 0.0389
yaw_noise_gain:
- 0.07
- 0.0699
- 0.0676
