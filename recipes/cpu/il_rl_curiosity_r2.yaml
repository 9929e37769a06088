# IL + RL with curiosity reward (baseline), Map + RGB policy, revision 2: the paper's PPO batch, IL+RL's learning
# rate chosen on the training houses, and the forward model trained as Burda et al. do: 3 epochs of minibatches of
# 1000 over each iteration's 8000 transitions (24 Adam steps; revision 1: 1 epoch at 1024 of 2000, 2 steps).
# Features: a frozen random small CNN (Burda's random features; the ResNet-18's cost: docs/learning.md, the
# curiosity probe). Reward: the prediction error only (no bump penalty, as both papers).
# Curve: coverage figure (IL+RL with Curiosity), label il_rl_curiosity_r2-ppo-last.
# Run: explorenav train --recipe recipes/cpu/il_rl_curiosity_r2.yaml [--set key.sub=value ...]
revision: 2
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
    total_steps: 1600000           # 1.6M env steps, as revision 1 (half the paper's 3.2M)
    n_envs: 2
    rollouts_per_env: 8            # 16 episodes an iteration, exp4nav's 8 envs x 2 (revision 1: 4)
    workers: null                  # one env process per env
    epochs: 5
    seq_len: 20                    # truncated BPTT chunk; hidden state carried (detached) across chunks
    lr: 3.0e-5                  # chosen on the training houses (docs/learning.md decision table)
    clip: 0.2
    gamma: 0.999
    gae_lambda: 0.95
    entropy_coef: 0.01             # paper
    value_coef: 1.0
    value_loss: huber
    max_grad_norm: null            # no gradient clipping (exp4nav)
    normalize_advantages: true     # per chunk
    init: checkpoints/cpu/il_rl_map_rgb/bc/best.pt   # the IL stage every Map+RGB IL+RL agent shares
    checkpoint_every: 5
    torch_threads: 1               # the trainer idles during the rollout: the policy acts in the env workers
    update_threads: 2              # update: the workers idle then
    reward:
      kind: curiosity              # forward-model prediction error in a fixed feature space
      bump_penalty: false          # curiosity only, as the baseline
      curiosity:
        features: small            # frozen random small CNN
        weights: null
        scale: 1.0
        normalize: true            # running std of the discounted intrinsic return (Burda et al.)
        epochs: 3                  # Burda et al.: several passes over each rollout batch
        batch_size: 1000           # 8 minibatches of the iteration's 8000 transitions
