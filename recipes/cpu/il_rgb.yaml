# IL only, RGB only
# Curve: ablation figure, centre.
# CPU profile: a 2-core machine. Small CNN encoders, 2 env workers that each play their episodes
# with a copy of the policy, then an update on both cores (throughput: README, `explorenav bench`).
# Run: explorenav train --recipe recipes/cpu/il_rgb.yaml [--set key.sub=value ...]
seed: 0
device: cpu
env:
  house_dir: data/houses
  split: train                     # the 20 training houses
  max_steps: 500                   # training episodes (paper)
  noise_eta: 0.0
model:
  variant: rgb
  encoder: small
  imagenet_weights: null
stages:
  - kind: bc                     # behavioural cloning on the demonstrations (paper §3.4, App. C.5)
    demos: data/demos/dataset      # replayed demo dataset folder (explorenav demos replay)
    epochs: 10
    batch_windows: 32              # exp4nav: 50-64 sequences per batch
    window_segments: 4             # 4 consecutive 20-step segments, hidden state carried between them
    seq_len: 20                    # RNN sequence length (paper)
    lr: 2.5e-4                     # exp4nav
    loader_workers: 0              # decode demo chunks in a prefetch thread (~0.25 ms a step), overlapping the model
    torch_threads: 2               # bench bc: 1258 samples/s vs 824 with a loader process and 1 thread
