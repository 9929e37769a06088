# BEYOND THE PAPER (issue 41): IL + RL, Map + RGB trained on 1000-step episodes. The paper trains on 500
# and tests on 1000; this agent asks how much of the learned explorer's gap to the frontier at 1000 steps is
# the training horizon. Everything else is revision 2's IL+RL Map+RGB (il_rl_map_rgb_r2.yaml): the same BC
# start, PPO settings and 1.6M env steps; 16 episodes an iteration, so an iteration is 16,000 env steps (100
# iterations, each update over twice the transitions).
# Curve: the "other agents" panel (not the paper's), label il_rl_map_rgb_h1000_r2-ppo-last.
# Run: explorenav train --recipe recipes/cpu/il_rl_map_rgb_h1000_r2.yaml
revision: 2
seed: 0
device: cpu
env:
  house_dir: data/houses
  split: train                     # the 20 training houses
  max_steps: 1000                  # training episodes: the test horizon (the paper trains on 500)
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
    init: checkpoints/cpu/il_rl_map_rgb/bc/best.pt   # the same BC start as il_rl_map_rgb_r2_s0
    checkpoint_every: 5
    torch_threads: 1               # the trainer idles during the rollout: the policy acts in the env workers
    update_threads: 2              # update: the workers idle then
    reward:
      kind: coverage               # alpha * new cells - beta * bump (env.reward_alpha / reward_beta)
