# `python -m src.bench target=train`: training samples/s (full forward + backward + Adam step of
# RsPoseNet, EPE loss) at 320x256 and at the quick start's size, and data-loader samples/s alone.
name: train

# (W, H) sizes of the training measurement
sizes: [[320, 256], [160, 128]]
# backbone of each size (paper's ResNet-34 at 320x256, the quick start's ResNet-18 at 160x128)
backbones: [resnet34, resnet18]
batch_size: 8
# timed training steps after the warm-up steps
steps: 6
warmup: 2
# data loader: synthetic processed frames at 320x256 in the layout, read with this many workers
loader_size: [320, 256]
loader_frames: 64
loader_workers: 2
loader_batch_size: 32
loader_epochs: 4
threads: null
