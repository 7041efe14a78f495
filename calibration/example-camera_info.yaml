# ROS camera_info of a wide-angle 768x576 ceiling camera (the lens of the
# bundled calibration/samples views). Any camera_info from ROS
# camera_calibration, OpenCV or `padtrack calibrate` drops in unchanged.
image_width: 768
image_height: 576
camera_name: "ceiling"
camera_matrix:
  rows: 3
  cols: 3
  data: [640.0, 0.0, 386.5, 0.0, 636.0, 290.25, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.3, 0.095, 0.0006, -0.0004, -0.012]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [640.0, 0.0, 386.5, 0.0, 0.0, 636.0, 290.25, 0.0, 0.0, 0.0, 1.0, 0.0]
