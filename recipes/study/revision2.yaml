# Revision 2 (docs/learning.md, "Revision 2: the learner settings"; issue: verdicts a reviewer would sign):
# training seeds for the headline and its ablation neighbours, and an agent that has met doors.
#   explorenav study plan recipes/study/revision2.yaml
#   explorenav study run recipes/study/revision2.yaml
# The BC stage has no revision-2 change, so IL Map+RGB's seed 0 is the shipped
# il_rl_map_rgb/bc (seed 0); seeds 1 and 2 are trained here with recipes/cpu/il_map_rgb.yaml.
# The PPO stages use the learning rate the decision runs chose for IL+RL (3e-5; recipes/study/decisions.yaml,
# docs/learning.md), under the names the claims table reads (explorenav/analysis/curves.py, SEEDED and CURVES):
# il_rl_map_rgb_r2_s{0,1,2} (PPO from the IL seed's bc/best.pt), the door agent il_rl_map_rgb_doors_r2 (PPO
# with env.door_mode passable from il_map_rgb_doors/bc) and the revised curiosity agent il_rl_curiosity_r2.
# RL only: revision 2's seed 0 (rl_map_rgb_r2_s0, recipes/cpu/rl_map_rgb_r2.yaml, 3e-4) did not hold up at full
# length on the training houses, so its seeds are revision 3 (rl_map_rgb_r3_s{0,1,2}, recipes/cpu/rl_map_rgb_r3.yaml,
# 1e-4: the full-length decision run of recipes/study/decisions.yaml; docs/learning.md, "RL only at full length").
name: revision2
setup:
  houses: {seed: 0, train: 20, test: 20}
  demos: {count: 693, seed: 0, passable_dataset: data/demos/dataset_passable}
trainings:
  # Revision 2's PPO stages (recipes/cpu/il_rl_map_rgb_r2.yaml: the paper's batch, IL+RL's learning rate from the
  # decision runs, docs/learning.md). Seed 0 first: it starts from the shipped BC stage and needs no new data.
  - {name: il_rl_map_rgb_r2_s0, recipe: recipes/cpu/il_rl_map_rgb_r2.yaml, out: checkpoints/cpu/il_rl_map_rgb_r2_s0}
  - {name: il_rl_map_rgb_r2_s1, recipe: recipes/cpu/il_rl_map_rgb_r2.yaml, out: checkpoints/cpu/il_rl_map_rgb_r2_s1,
     set: [seed=1, ppo.init=checkpoints/cpu/il_map_rgb_s1/bc/best.pt]}
  - {name: il_rl_map_rgb_r2_s2, recipe: recipes/cpu/il_rl_map_rgb_r2.yaml, out: checkpoints/cpu/il_rl_map_rgb_r2_s2,
     set: [seed=2, ppo.init=checkpoints/cpu/il_map_rgb_s2/bc/best.pt]}
  # the door agent: PPO in passable-door training houses from the BC stage trained on passable-door replays
  - {name: il_rl_map_rgb_doors_r2, recipe: recipes/cpu/il_rl_map_rgb_r2.yaml, out: checkpoints/cpu/il_rl_map_rgb_doors_r2,
     set: [env.door_mode=passable, ppo.init=checkpoints/cpu/il_map_rgb_doors/bc/best.pt]}
  - {name: il_rl_curiosity_r2, recipe: recipes/cpu/il_rl_curiosity_r2.yaml, out: checkpoints/cpu/il_rl_curiosity_r2}
  # beyond the paper (issue 41): the same IL+RL trained on 1000-step episodes
  - {name: il_rl_map_rgb_h1000_r2, recipe: recipes/cpu/il_rl_map_rgb_h1000_r2.yaml, out: checkpoints/cpu/il_rl_map_rgb_h1000_r2}
  # RL only, from scratch: revision 2's 3e-4 (seed 0 only, shipped), then revision 3's 1e-4 with three seeds
  - {name: rl_map_rgb_r2_s0, recipe: recipes/cpu/rl_map_rgb_r2.yaml, out: checkpoints/cpu/rl_map_rgb_r2_s0}
  - {name: rl_map_rgb_r3_s0, recipe: recipes/cpu/rl_map_rgb_r3.yaml, out: checkpoints/cpu/rl_map_rgb_r3_s0}
  - {name: rl_map_rgb_r3_s1, recipe: recipes/cpu/rl_map_rgb_r3.yaml, out: checkpoints/cpu/rl_map_rgb_r3_s1, set: [seed=1]}
  - {name: rl_map_rgb_r3_s2, recipe: recipes/cpu/rl_map_rgb_r3.yaml, out: checkpoints/cpu/rl_map_rgb_r3_s2, set: [seed=2]}
  - {name: il_map_rgb_s1, recipe: recipes/cpu/il_map_rgb.yaml, out: checkpoints/cpu/il_map_rgb_s1, set: [seed=1]}
  - {name: il_map_rgb_s2, recipe: recipes/cpu/il_map_rgb.yaml, out: checkpoints/cpu/il_map_rgb_s2, set: [seed=2]}
  # the door agent's IL stage: the same demos replayed with door panels drawn but passable
  - {name: il_map_rgb_doors, recipe: recipes/cpu/il_map_rgb.yaml, out: checkpoints/cpu/il_map_rgb_doors,
     set: [bc.demos=data/demos/dataset_passable, env.door_mode=passable]}
evaluations:
  - task: coverage
    agents: [il_map_rgb_s1/bc, il_map_rgb_s2/bc]
    steps: 1000
    runs: 3
  - task: coverage
    agents: [il_map_rgb_doors/bc]
    steps: 1000
    runs: 3
  - task: affordance
    agents: [il_map_rgb_doors/bc]
    runs: 3
  - task: coverage
    agents: [il_rl_map_rgb_r2_s0/ppo, il_rl_map_rgb_r2_s1/ppo, il_rl_map_rgb_r2_s2/ppo, il_rl_map_rgb_doors_r2/ppo,
             il_rl_curiosity_r2/ppo, il_rl_map_rgb_h1000_r2/ppo, rl_map_rgb_r2_s0/ppo, rl_map_rgb_r3_s0/ppo,
             rl_map_rgb_r3_s1/ppo, rl_map_rgb_r3_s2/ppo]
    steps: 1000
    runs: 3
  - task: noise
    agents: [il_rl_map_rgb_r2_s0/ppo, il_rl_map_rgb_r2_s1/ppo, il_rl_map_rgb_r2_s2/ppo, il_rl_map_rgb_h1000_r2/ppo]
    noise: [0, 0.02, 0.04, 0.06, 0.08, 0.10]
    runs: 3
  - task: affordance
    agents: [il_rl_map_rgb_doors_r2/ppo, il_rl_map_rgb_r2_s0/ppo]
    runs: 3
  # beyond the paper (issue 41): where, if anywhere, the 1000-step agent passes Frontier; 15-30% as the paper
  # study's noise_high (Frontier's are there), 1 run
  - task: noise
    agents: [il_rl_map_rgb_h1000_r2/ppo]
    noise: [0.15, 0.20, 0.30]
    runs: 1
    results: noise_high
  # beyond the paper (issue 41): the diagnostics' rollouts, on the training houses only
  # (explorenav probe horizon results/coverage_train/il_rl_map_rgb_h1000_r2-ppo-last results/coverage_train/il_rl_map_rgb_r2_s0-ppo-last)
  # RL only's seed 0 at full length on the training houses, beside its 0.4M decision run (results/decisions):
  # whether 3e-4 still holds at 1.6M is judged there, never on the test houses (docs/learning.md)
  - task: coverage
    split: train
    agents: [il_rl_map_rgb_h1000_r2/ppo, il_rl_map_rgb_r2_s0/ppo, rl_map_rgb_r2_s0/ppo]
    steps: 1000
    runs: 1
    results: coverage_train
  # Downstream at revision 2, after the trainings: localisation and SPL after the explorations of IL+RL Map+RGB's
  # three seeds and curiosity revision 2, as recipes/study/paper.yaml ran them for revision 1 (20 test houses x 50
  # queries); the claims rows take these agents once they have results (docs/claims.md, "Seeds and revisions").
  - task: localization
    agents: [il_rl_map_rgb_r2_s0/ppo, il_rl_map_rgb_r2_s1/ppo, il_rl_map_rgb_r2_s2/ppo, il_rl_curiosity_r2/ppo]
  - task: spl
    agents: [il_rl_map_rgb_r2_s0/ppo, il_rl_map_rgb_r2_s1/ppo, il_rl_map_rgb_r2_s2/ppo, il_rl_curiosity_r2/ppo]
figures: null
