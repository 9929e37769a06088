# Revision 2's learner settings, chosen on the TRAINING houses only (docs/learning.md,
# "Revision 2: the learner settings"). Short PPO runs of 0.4M env steps on the paper's batch
# (16 episodes per iteration), one learning rate each, for IL+RL (from the shipped BC stage)
# and for RL only (from scratch); each is then scored on the training houses' episode set
# (eval --split train: 20 houses x 5 starts, 1000 steps, 1 run). Revision 1's runs (batch 4,
# lr 1e-5) are the baseline: their first 0.4M steps are in their shipped metrics.
#   explorenav study plan recipes/study/decisions.yaml
#   explorenav study run recipes/study/decisions.yaml
name: decisions
setup:
  houses: {seed: 0, train: 20, test: 20}
  demos: null
trainings:
  - {name: il_rl_map_rgb_b16_lr1e-4, recipe: recipes/cpu/decisions/il_rl_map_rgb.yaml,
     out: checkpoints/cpu/decisions/il_rl_map_rgb_b16_lr1e-4, set: [ppo.lr=1e-4]}
  - {name: rl_map_rgb_b16_lr3e-4, recipe: recipes/cpu/decisions/rl_map_rgb.yaml,
     out: checkpoints/cpu/decisions/rl_map_rgb_b16_lr3e-4, set: [ppo.lr=3e-4]}
  - {name: il_rl_map_rgb_b16_lr3e-5, recipe: recipes/cpu/decisions/il_rl_map_rgb.yaml,
     out: checkpoints/cpu/decisions/il_rl_map_rgb_b16_lr3e-5, set: [ppo.lr=3e-5]}
  - {name: il_rl_map_rgb_b16_lr1e-5, recipe: recipes/cpu/decisions/il_rl_map_rgb.yaml,
     out: checkpoints/cpu/decisions/il_rl_map_rgb_b16_lr1e-5, set: [ppo.lr=1e-5]}
  - {name: rl_map_rgb_b16_lr1e-4, recipe: recipes/cpu/decisions/rl_map_rgb.yaml,
     out: checkpoints/cpu/decisions/rl_map_rgb_b16_lr1e-4, set: [ppo.lr=1e-4]}
  # IL+RL at 3e-4 is not run: at 1e-4 the final IL+RL policy already bumps 7x as often as its BC start
  # and covers less at 500 steps (docs/learning.md), so the candidates above 1e-4 are dropped for IL+RL.
  - {name: rl_map_rgb_b16_lr1e-3, recipe: recipes/cpu/decisions/rl_map_rgb.yaml,
     out: checkpoints/cpu/decisions/rl_map_rgb_b16_lr1e-3, set: [ppo.lr=1e-3]}
  # RL only at full length: revision 2's 3e-4 (seed 0, recipes/study/revision2.yaml) lost coverage on the training
  # houses between 0.4M and 1.6M steps (docs/learning.md, "RL only at full length"); 1e-4, its tie at 0.4M, run as long
  - {name: rl_map_rgb_b16_lr1e-4_1m6, recipe: recipes/cpu/decisions/rl_map_rgb.yaml,
     out: checkpoints/cpu/decisions/rl_map_rgb_b16_lr1e-4_1m6, set: [ppo.lr=1e-4, ppo.total_steps=1600000]}
evaluations:
  - task: coverage
    split: train
    agents: [il_rl_map_rgb_b16_lr1e-4/ppo, rl_map_rgb_b16_lr3e-4/ppo, il_rl_map_rgb_b16_lr3e-5/ppo,
             il_rl_map_rgb_b16_lr1e-5/ppo, rl_map_rgb_b16_lr1e-4/ppo, rl_map_rgb_b16_lr1e-3/ppo,
             rl_map_rgb_b16_lr1e-4_1m6/ppo]
    steps: 1000
    runs: 1
    results: decisions
  # the IL+RL runs' common start (the shipped BC stage) and revision 1's finished IL+RL (1.6M steps) on the
  # same episodes: does the training-house evaluation agree with the training coverage of a policy?
  - task: coverage
    split: train
    agents: [checkpoints/cpu/il_rl_map_rgb/bc/best.pt, checkpoints/cpu/il_rl_map_rgb/ppo/last.pt]
    steps: 1000
    runs: 1
    results: decisions
figures: null
