# OpenCV DIS optical flow (default). Keys left null use src.data.prepare.flow.DISFlow's tuned
# defaults; any cv2.DISOpticalFlow setter can be given (finest_scale -> setFinestScale).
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
