"""Learning the exploration policy: network, behavioural cloning, PPO, recipes.

Modules (import them directly; this package imports nothing heavy so that
env worker processes and recipe validation never pay for torch):

  recipe    YAML recipes: typed, validated settings of a training run (no torch)
  resnet    ResNet-18 with torchvision parameter names; ImageNet weight loading
  policy    the paper's policy network (encoders -> fc -> GRU -> policy/value heads)
  agent     PolicyAgent, PolicyBatch: a checkpoint behind the Agent protocol, one episode or several at once
  envpool   lock-step env workers (subprocesses or in-process; no torch)
  rewards   extrinsic reward-yielding locations (an env wrapper, no torch)
  curiosity forward-model prediction error in a frozen feature space
  acting    the one rollout loop (play_rollout), per-episode action sampling, the workers' policy copy
  stage     what bc and ppo share: StageRun (how a stage runs), Callback seams, checkpoint payload
  ppo       recurrent PPO (rollout buffer, GAE, truncated-BPTT update, loop)
  bc        truncated-BPTT behavioural cloning on demonstrations
  demo_stream  demo windows in a seeded order, optionally decoded in reader processes (no torch)
  checkpoint atomic checkpoints, RNG states, code version
  metrics   CSV / JSONL (/ TensorBoard) logs and the live progress display
  train     run a recipe's stages in order (their benchmarks: explorenav.bench)
"""
