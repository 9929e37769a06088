revision: 1
seed: 2
device: cpu
env:
  house_dir: data/houses
  split: train
  houses: null
  door_mode: open
  noise_eta: 0.0
  max_steps: 500
  image_size: 80
  reward_alpha: 0.0005
  reward_beta: 0.006
model:
  variant: map_rgb
  encoder: small
  imagenet_weights: null
  use_bump: false
  feature_size: 128
  hidden_size: 128
  head_size: 32
stages:
- kind: bc
  demos: data/demos/dataset
  epochs: 10
  batch_windows: 32
  window_segments: 4
  seq_len: 20
  lr: 0.00025
  adam_eps: 1.0e-05
  max_grad_norm: null
  loader_workers: 0
  max_updates: null
  max_windows_per_epoch: null
  max_val_windows: null
  torch_threads: 2
