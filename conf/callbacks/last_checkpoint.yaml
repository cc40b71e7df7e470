# The resumable checkpoint: <run>/checkpoints/last.ckpt, replaced after every validation, with the
# optimiser state and the phase state (resume with ckpt_path=<run>/checkpoints/last.ckpt).
# A ModelCheckpoint of its own because the best checkpoint (model_checkpoint) keeps weights only.
last_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: null
  # monitor null + save_top_k 1: the latest epoch, under this fixed name
  filename: last
  monitor: null
  save_top_k: 1
  save_last: false
  save_weights_only: false
  enable_version_counter: false
  auto_insert_metric_name: false
