# RL only, Map + RGB (ablation: no imitation), revision 3: revision 2's settings (the paper's PPO batch of 16
# episodes) with lr 1e-4, chosen at full length on the training houses (docs/learning.md, "RL only at full
# length"; recipes/study/decisions.yaml, rl_map_rgb_b16_lr1e-4_1m6): revision 2's 3e-4 lost coverage after 0.4M steps.
# Curve: ablation figure, left (Map+RGB: RL vs IL vs IL+RL); its seeds rl_map_rgb_r3_s{0,1,2}
# (recipes/study/revision2.yaml, --set seed=N).
# Run: explorenav train --recipe recipes/cpu/rl_map_rgb_r3.yaml [--set key.sub=value ...]
revision: 3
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
    lr: 1.0e-4                     # chosen at full length on the training houses (docs/learning.md; 3e-4 unstable after 0.4M)
    clip: 0.2
    gamma: 0.999
    gae_lambda: 0.95
    entropy_coef: 0.01             # paper
    value_coef: 1.0
    value_loss: huber
    max_grad_norm: null            # no gradient clipping (exp4nav)
    normalize_advantages: true     # per chunk
    init: scratch                  # RL only: random initialisation
    checkpoint_every: 5
    torch_threads: 1               # the trainer idles during the rollout: the policy acts in the env workers
    update_threads: 2              # update: the workers idle then
    reward:
      kind: coverage               # alpha * new cells - beta * bump (env.reward_alpha / reward_beta)
