# IL only, Map + RGB (ablation: no RL)
# Curve: ablation figure, left.
# Paper profile: one GPU. ResNet-18 encoders (ImageNet-initialised), 8 envs, 3.2M PPO steps.
# Needs torchvision's resnet18 ImageNet state dict at weights/resnet18_imagenet.pth
# (torch.save(torchvision.models.resnet18(weights='IMAGENET1K_V1').state_dict(), path)),
# or --set model.imagenet_weights=null for random initialisation.
# Run: explorenav train --recipe recipes/paper/il_map_rgb.yaml [--set key.sub=value ...]
seed: 0
device: cuda
env:
  house_dir: data/houses
  split: train                     # the 20 training houses
  max_steps: 500                   # training episodes (paper)
  noise_eta: 0.0
model:
  variant: map_rgb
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
