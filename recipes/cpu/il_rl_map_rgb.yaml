# IL + RL, Map + RGB (the paper's method)
# Curve: coverage figure (IL+RL Map+RGB) and ablations (left, centre, right).
# CPU profile: a 2-core machine. Small CNN encoders, 2 env workers, 1 torch thread
# (the learner shares the 2 cores with the env workers; see README/report for throughput).
# Run: explorenav train --recipe recipes/cpu/il_rl_map_rgb.yaml [--set key.sub=value ...]
seed: 0
device: cpu
env:
  house_dir: data/houses
  split: train                     # the 20 training houses
  max_steps: 500                   # training episodes (paper)
  noise_eta: 0.0
model:
  variant: map_rgb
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
    loader_workers: 1              # processes decoding demo chunks (~0.25 ms a step each)
    torch_threads: 1
  - kind: ppo                    # recurrent PPO (paper App. C.3, exp4nav defaults)
    total_steps: 1600000          # 1.6M env steps (half the paper's 3.2M): about 2-2.5 h at ~200 steps/s on 2 idle cores
    n_envs: 2
    rollouts_per_env: 2            # full 500-step episodes per env per iteration (exp4nav)
    workers: null                  # one env process per env
    epochs: 5
    seq_len: 20                    # truncated BPTT chunk; hidden state carried (detached) across chunks
    lr: 1.0e-5                     # paper
    clip: 0.2
    gamma: 0.999
    gae_lambda: 0.95
    entropy_coef: 0.01             # paper
    value_coef: 1.0
    value_loss: huber
    max_grad_norm: null            # no gradient clipping (exp4nav)
    normalize_advantages: true     # per chunk
    init: previous                 # start from the bc stage's best checkpoint when there is one
    checkpoint_every: 5
    torch_threads: 1               # rollout: the learner shares the 2 cores with the env workers
    update_threads: 2              # update: the workers idle then (bench train: 193 vs 144-160 steps/s with 1)
    reward:
      kind: coverage               # alpha * new cells - beta * bump (env.reward_alpha / reward_beta)
