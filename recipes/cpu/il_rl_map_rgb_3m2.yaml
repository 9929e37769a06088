# IL + RL, Map+RGB, continued to the paper's 3.2M PPO steps (the ablations compare agents at 1.6M).
# The PPO stage of checkpoints/cpu/il_rl_map_rgb (1.6M steps, finished) goes on in a new folder, so the
# 1.6M agent stays as it is; iterations 801-1600 are logged here.
# Run: explorenav train --recipe recipes/cpu/il_rl_map_rgb_3m2.yaml --out checkpoints/cpu/il_rl_map_rgb_3m2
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
  - kind: ppo                    # recurrent PPO (paper App. C.3, exp4nav defaults)
    total_steps: 3200000          # the paper's 3.2M env steps: the 1.6M run carried on for 1.6M more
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
    init: checkpoints/cpu/il_rl_map_rgb/ppo/last.pt  # the finished 1.6M run of IL + RL Map+RGB
    init_mode: continue           # its optimiser, counters and RNG too: iterations 801-1600 of one run
    checkpoint_every: 5
    torch_threads: 1               # the trainer idles during the rollout: the policy acts in the env workers (acting: auto)
    update_threads: 2              # update: the workers idle then (bench train: 193 vs 144-160 steps/s with 1)
    reward:
      kind: coverage               # alpha * new cells - beta * bump (env.reward_alpha / reward_beta)
