# OpenCV DIS optical flow (default). Keys left null keep the preset's value; any
# cv2.DISOpticalFlow setter can be given (finest_scale -> setFinestScale).
# Measured on a simulated handheld sequence (640x512 raw -> 320x256, 10 frames, verify=true):
#   medium (finest_scale 1):  depth median rel. error 1.3%, GS1-flow error 0.085 px, 88% px
#   medium, finest_scale=0:   depth 0.8%, GS1-flow 0.085 px, 89% px, but ~5x the flow time
# so the default is the plain medium preset (GS1-flow error is set by the mocap, not the flow).
method: dis
preset: medium
finest_scale: null
patch_size: null
patch_stride: null
gradient_descent_iterations: null
variational_refinement_iterations: null
variational_refinement_alpha: null
variational_refinement_delta: null
variational_refinement_gamma: null
use_mean_normalization: null
use_spatial_propagation: null
