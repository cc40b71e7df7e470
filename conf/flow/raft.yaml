# torchvision RAFT; the weights cannot be downloaded here: give a state_dict file
# (e.g. torchvision's raft_large_C_T_SKHT_V2 checkpoint saved on another machine).
method: raft
model: raft_small # raft_small | raft_large
weights: ??? # path of the state_dict (.pth)
iters: 12
device: cpu
