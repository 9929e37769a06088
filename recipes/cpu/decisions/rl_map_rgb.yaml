# Decision runs for revision 2 (docs/learning.md, "Revision 2: the learner settings"):
# RL only Map+RGB on the paper's batch, 0.4M env steps, from random initialisation.
# Training houses only; the learning rate comes from the study file (recipes/study/decisions.yaml).
revision: 2
seed: 0
device: cpu
env:
  house_dir: data/houses
  split: train
  max_steps: 500
  noise_eta: 0.0
model:
  variant: map_rgb
  encoder: small
  imagenet_weights: null
stages:
  - kind: ppo
    total_steps: 400000            # a decision run: 50 iterations of 16 episodes
    n_envs: 2
    rollouts_per_env: 8            # 16 episodes per iteration, exp4nav's 8 envs x 2 (revision 1: 2 x 2 = 4)
    workers: null
    epochs: 5
    seq_len: 20
    lr: 1.0e-5                     # the paper's; the study file sets the candidates
    clip: 0.2
    gamma: 0.999
    gae_lambda: 0.95
    entropy_coef: 0.01
    value_coef: 1.0
    value_loss: huber
    max_grad_norm: null
    normalize_advantages: true
    init: scratch                  # RL only: random initialisation
    checkpoint_every: 5
    torch_threads: 1
    update_threads: 2
    reward:
      kind: coverage
