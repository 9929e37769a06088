# IL + RL, RGB only
# Curve: coverage figure (IL+RL RGB) and ablation figure, centre.
# Paper profile: one GPU. ResNet-18 encoders (ImageNet-initialised), 8 envs, 3.2M PPO steps.
# Needs torchvision's resnet18 ImageNet state dict at weights/resnet18_imagenet.pth
# (torch.save(torchvision.models.resnet18(weights='IMAGENET1K_V1').state_dict(), path)),
# or --set model.imagenet_weights=null for random initialisation.
# Run: explorenav train --recipe recipes/paper/il_rl_rgb.yaml [--set key.sub=value ...]
seed: 0
device: cuda
env:
  house_dir: data/houses
  split: train                     # the 20 training houses
  max_steps: 500                   # training episodes (paper)
  noise_eta: 0.0
model:
  variant: rgb
  encoder: resnet18
  imagenet_weights: weights/resnet18_imagenet.pth
stages:
  - kind: bc                     # behavioural cloning on the demonstrations (paper §3.4, App. C.5)
    demos: data/demos/dataset      # replayed demo dataset folder (explorenav demos replay)
    epochs: 20
    batch_windows: 50              # exp4nav: 50-64 sequences per batch
    window_segments: 4             # 4 consecutive 20-step segments, hidden state carried between them
    seq_len: 20                    # RNN sequence length (paper)
    lr: 2.5e-4                     # exp4nav
    loader_workers: 4              # processes decoding demo chunks (~0.25 ms a step each)
    torch_threads: null
  - kind: ppo                    # recurrent PPO (paper App. C.3, exp4nav defaults)
    total_steps: 3200000          # 3.2M env steps = 6400 episodes x 500 (paper §4.1)
    n_envs: 8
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
    init: previous                 # start from the bc stage's best checkpoint when there is one
    checkpoint_every: 5
    torch_threads: null
    reward:
      kind: coverage               # alpha * new cells - beta * bump (env.reward_alpha / reward_beta)
