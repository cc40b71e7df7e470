_target_: lightning.pytorch.trainer.Trainer

default_root_dir: ${paths.output_dir}

min_epochs: 1
# the sum of model.phases' epochs (pose models); 10 for a model without phases (RsDepthNet)
max_epochs: ${phase_epochs:${oc.select:model.phases,null},10}

accelerator: auto
devices: 1

# mixed precision for extra speed-up on GPUs; 32-true on CPU
precision: 32-true

check_val_every_n_epoch: 1
log_every_n_steps: 10

# set true for bit-exact reproducibility (slower)
deterministic: false

# often-set Trainer options, at Lightning's defaults, so that `trainer.<key>=...` needs no `+`
# (any other Trainer argument: `+trainer.<key>=...`; a misspelled one is named with the closest)
gradient_clip_val: null
accumulate_grad_batches: 1
fast_dev_run: false
limit_train_batches: null
limit_val_batches: null
limit_test_batches: null
