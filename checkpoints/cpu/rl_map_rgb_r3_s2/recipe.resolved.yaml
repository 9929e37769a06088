revision: 3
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
- kind: ppo
  total_steps: 1600000
  n_envs: 2
  rollouts_per_env: 8
  workers: null
  epochs: 5
  seq_len: 20
  lr: 0.0001
  adam_eps: 1.0e-05
  clip: 0.2
  gamma: 0.999
  gae_lambda: 0.95
  entropy_coef: 0.01
  value_coef: 1.0
  value_loss: huber
  max_grad_norm: null
  normalize_advantages: true
  bootstrap_truncated: true
  init: scratch
  init_mode: weights
  checkpoint_every: 5
  acting: auto
  torch_threads: 1
  update_threads: 2
  reward:
    kind: coverage
    bump_penalty: true
    curiosity:
      features: small
      weights: null
      feature_size: 512
      scale: 1.0
      normalize: true
      lr: 0.0001
      epochs: 1
      batch_size: 1024
      hidden: 512
    extrinsic:
      density_per_m2: 1.0
      radius_m: 0.5
      value: null
