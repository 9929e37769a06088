# The paper's study on the cpu recipes: every training, evaluation and figure behind
# paper_figures/ and paper_figures/claims.md.
#   explorenav study plan recipes/study/paper.yaml     what is done, what is left, what it costs
#   explorenav study run recipes/study/paper.yaml      run the rest (resumes after a kill)
#   explorenav study run recipes/study/paper.yaml --ray local|HOST:PORT
# Agents: baselines by name; NAME/bc and NAME/ppo are the checkpoints of the trainings below.
# IL-only agents are the bc stages of the IL+RL runs (the IL recipes recipes/cpu/il_*.yaml have
# the same bc stage, so they are not trained twice).
name: paper
setup:
  houses: {seed: 0, train: 20, test: 20}
  demos: {count: 693, seed: 0}
trainings:
  - {name: il_rl_map_rgb, recipe: recipes/cpu/il_rl_map_rgb.yaml, out: checkpoints/cpu/il_rl_map_rgb}
  - {name: il_rl_rgb, recipe: recipes/cpu/il_rl_rgb.yaml, out: checkpoints/cpu/il_rl_rgb}
  - {name: il_rl_map, recipe: recipes/cpu/il_rl_map.yaml, out: checkpoints/cpu/il_rl_map}
  - {name: rl_map_rgb, recipe: recipes/cpu/rl_map_rgb.yaml, out: checkpoints/cpu/rl_map_rgb}
  - {name: il_rl_curiosity, recipe: recipes/cpu/il_rl_curiosity.yaml, out: checkpoints/cpu/il_rl_curiosity}
  - {name: il_rl_extrinsic_1, recipe: recipes/cpu/il_rl_extrinsic_1.yaml, out: checkpoints/cpu/il_rl_extrinsic_1}
  - {name: il_rl_extrinsic_4, recipe: recipes/cpu/il_rl_extrinsic_4.yaml, out: checkpoints/cpu/il_rl_extrinsic_4}
  # RL only RGB and Map before the noise-trained agent: they decide five of the claims table's rows, it one
  - {name: rl_rgb, recipe: recipes/cpu/rl_rgb.yaml, out: checkpoints/cpu/rl_rgb}
  - {name: rl_map, recipe: recipes/cpu/rl_map.yaml, out: checkpoints/cpu/rl_map}
  - {name: il_rl_map_rgb_noise10, recipe: recipes/cpu/il_rl_map_rgb_noise10.yaml, out: checkpoints/cpu/il_rl_map_rgb_noise10}
  # the shipped run carried on to the paper's 3.2M PPO steps, in its own folder (the ablations compare
  # at 1.6M, so it trains last)
  - {name: il_rl_map_rgb_3m2, recipe: recipes/cpu/il_rl_map_rgb_3m2.yaml, out: checkpoints/cpu/il_rl_map_rgb_3m2}
evaluations:
  # The coverage figure and the ablations: 100 episodes x 1000 steps x 3 runs.
  - task: coverage
    agents: [random, straight, frontier, frontier_tuned, oracle,
             il_rl_map_rgb/ppo, il_rl_rgb/ppo, il_rl_map/ppo, il_rl_curiosity/ppo,
             il_rl_map_rgb/bc, il_rl_rgb/bc, il_rl_map/bc,
             rl_map_rgb/ppo, rl_rgb/ppo, rl_map/ppo,
             il_rl_extrinsic_1/ppo, il_rl_extrinsic_4/ppo, il_rl_map_rgb_noise10/ppo, il_rl_map_rgb_3m2/ppo]
    steps: 1000
    runs: 3
  # Odometry noise, eta = 0-10% (3 runs), and beyond the paper 15-30% (1 run).
  - task: noise
    agents: [frontier, frontier_tuned, il_rl_map_rgb/ppo, il_rl_rgb/ppo, il_rl_map_rgb_noise10/ppo]
    noise: [0, 0.02, 0.04, 0.06, 0.08, 0.10]
    runs: 3
  - task: noise
    agents: [frontier, frontier_tuned, il_rl_map_rgb/ppo]
    noise: [0.15, 0.20, 0.30]
    runs: 1
    results: noise_high              # drawn with the noise figure (explorenav.figures.inputs.NOISE_BEYOND)
  # Beyond the paper: frontier_tuned on its own gtsam pose graph (frontier_pg, docs/slam.md), 1 run.
  - task: noise
    agents: [frontier_pg]
    noise: [0.04, 0.10]
    runs: 1
  # Beyond the paper, docs/slam.md: the first 20 benchmark episodes with their frames, then the pose
  # graph and reconstruction (true, dead-reckoned, optimised poses) on every noisy one; and frontier_pg
  # on the same episodes.
  - task: noise
    agents: [frontier_tuned]
    noise: [0, 0.04, 0.10]
    runs: 1
    episodes: 20
    save_frames: true
    results: slam/noise_first20
    map_study: slam
  - task: noise
    agents: [frontier_pg]
    noise: [0, 0.04, 0.10]
    runs: 1
    episodes: 20
    results: slam/noise_first20
  # Beyond the paper: what RL fine-tuning gains on the training houses against the test houses
  # (docs/findings.md, "RL fine-tuning made the RGB-only agent worse"), 25 episodes, 1 run.
  - task: coverage
    split: train
    agents: [il_rl_rgb/bc, il_rl_rgb/ppo, il_rl_map_rgb/bc, il_rl_map_rgb/ppo]
    episodes: 25
    runs: 1
  # Doors drawn but passable.
  - task: affordance
    agents: [frontier, frontier_tuned, il_rl_map_rgb/ppo, il_rl_rgb/ppo, il_rl_map/ppo, il_rl_curiosity/ppo,
             il_rl_extrinsic_1/ppo, il_rl_extrinsic_4/ppo, il_rl_map_rgb_noise10/ppo]
    runs: 3
  # The localisation descriptor, chosen without the test houses: training houses 0-4 x 50 queries
  # (results/localization_train/, docs/findings.md).
  - task: localization
    split: train
    houses: 5
    agents: [frontier_tuned, straight]
    features: colour-layout
  - task: localization
    split: train
    houses: 5
    agents: [frontier_tuned, straight]
    features: resnet18-random
  # Downstream: 20 test houses x 50 queries.
  - task: localization
    agents: [il_rl_map_rgb/ppo, il_rl_curiosity/ppo, frontier, frontier_tuned, straight, random]
  - task: spl
    agents: [il_rl_map_rgb/ppo, il_rl_curiosity/ppo, frontier, frontier_tuned, straight, random]
figures: {out: paper_figures}
