# RL only, RGB only
# Curve: ablation figure, centre (RGB: RL vs IL vs IL+RL).
# CPU profile: a 2-core machine. Small CNN encoders, 2 env workers that each play their episodes
# with a copy of the policy, then an update on both cores (throughput: README, `explorenav bench`).
# Run: explorenav train --recipe recipes/cpu/rl_rgb.yaml [--set key.sub=value ...]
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
  - kind: ppo                    # recurrent PPO (paper App. C.3, exp4nav defaults)
    total_steps: 1600000          # 1.6M env steps (half the paper's 3.2M): ~2.8 h at 157 steps/s on 2 idle AVX2 cores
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
    init: previous                 # no earlier stage here, so this resolves to scratch (random initialisation)
    checkpoint_every: 5
    torch_threads: 1               # the trainer idles during the rollout: the policy acts in the env workers (acting: auto)
    update_threads: 2              # update: the workers idle then (bench train: 193 vs 144-160 steps/s with 1)
    reward:
      kind: coverage               # alpha * new cells - beta * bump (env.reward_alpha / reward_beta)
