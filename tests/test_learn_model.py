"""ResNet-18 (torchvision naming), the policy network, and PolicyAgent."""

from __future__ import annotations

import collections
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from explorenav.agents.base import Agent
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.errors import ExploreNavError
from explorenav.learn.agent import PolicyAgent
from explorenav.learn.checkpoint import save_checkpoint
from explorenav.learn.policy import ImageEncoder, PolicyNet, obs_keys
from explorenav.learn.recipe import ModelConfig
from explorenav.learn.resnet import ResNet18, load_imagenet_weights

# torchvision.models.resnet18().state_dict(): 122 entries; a sample of names and shapes.
TORCHVISION_SHAPES = {
    "conv1.weight": (64, 3, 7, 7),
    "bn1.running_mean": (64,),
    "bn1.num_batches_tracked": (),
    "layer1.0.conv1.weight": (64, 64, 3, 3),
    "layer1.1.bn2.bias": (64,),
    "layer2.0.conv1.weight": (128, 64, 3, 3),
    "layer2.0.downsample.0.weight": (128, 64, 1, 1),
    "layer2.0.downsample.1.running_var": (128,),
    "layer3.1.conv2.weight": (256, 256, 3, 3),
    "layer4.0.downsample.0.weight": (512, 256, 1, 1),
    "layer4.1.bn2.weight": (512,),
    "fc.weight": (1000, 512),
    "fc.bias": (1000,),
}


def test_resnet18_has_torchvision_names_and_shapes():
    sd = ResNet18().state_dict()
    assert len(sd) == 122
    for k, shape in TORCHVISION_SHAPES.items():
        assert tuple(sd[k].shape) == shape, k
    blocks = {k.rsplit(".", 2)[0] for k in sd if k.startswith("layer")}
    assert {f"layer{i}.{j}" for i in range(1, 5) for j in range(2)} <= {b.rsplit(".", 1)[0] if b.count(".") > 1 else b for b in blocks}
    out = ResNet18().eval()(torch.zeros(2, 3, 80, 80))
    assert out.shape == (2, 1000)


def test_imagenet_weights_load_into_every_encoder(tmp_path):
    torch.manual_seed(1)
    source = ResNet18()
    with torch.no_grad():
        for p in source.parameters():
            p.add_(torch.randn_like(p) * 0.01)
        source.bn1.running_mean.fill_(0.25)
    path = tmp_path / "resnet18-imagenet.pth"
    torch.save(source.state_dict(), path)  # exactly what torch.save(torchvision resnet18.state_dict()) writes

    net = PolicyNet(ModelConfig(variant="map_rgb", encoder="resnet18", imagenet_weights=str(path)))
    src = source.state_dict()
    for key in ("rgb", "coarse_map", "fine_map"):
        got = net.encoders[key].net.state_dict()
        for k, v in src.items():
            if not k.startswith("fc."):
                assert torch.equal(got[k], v), (key, k)
        assert got["fc.weight"].shape == (128, 512)  # the final fc is replaced, 512 -> 128

    torch.save({"state_dict": src}, tmp_path / "wrapped.pth")
    load_imagenet_weights(ResNet18(128), tmp_path / "wrapped.pth")


def test_imagenet_weight_errors_are_one_line(tmp_path):
    model = ResNet18(128)
    with pytest.raises(ExploreNavError, match="no such file"):
        load_imagenet_weights(model, tmp_path / "missing.pth")
    (tmp_path / "garbage.pth").write_bytes(b"not a torch file at all")
    with pytest.raises(ExploreNavError, match="not a readable torch state dict"):
        load_imagenet_weights(model, tmp_path / "garbage.pth")
    sd = ResNet18().state_dict()
    del sd["layer3.0.conv1.weight"]
    torch.save(sd, tmp_path / "missing_key.pth")
    with pytest.raises(ExploreNavError, match="missing layer3.0.conv1.weight"):
        load_imagenet_weights(model, tmp_path / "missing_key.pth")
    sd = ResNet18().state_dict()
    sd["conv1.weight"] = torch.zeros(64, 1, 7, 7)
    torch.save(sd, tmp_path / "bad_shape.pth")
    with pytest.raises(ExploreNavError) as err:
        load_imagenet_weights(model, tmp_path / "bad_shape.pth")
    assert "conv1.weight has shape (64, 1, 7, 7)" in str(err.value) and "\n" not in str(err.value)
    torch.save({"a": 1}, tmp_path / "foreign.pth")
    with pytest.raises(ExploreNavError, match="state dict of tensors"):
        load_imagenet_weights(model, tmp_path / "foreign.pth")


@pytest.mark.parametrize("kind", ["small", "resnet18"])
def test_folded_normalisation_equals_imagenet_normalisation(kind):
    torch.manual_seed(0)
    enc = ImageEncoder(kind, 128, 80).eval()
    x = torch.randint(0, 256, (3, 80, 80, 3), dtype=torch.uint8)
    ref = enc.net(enc.normalize(x))
    assert torch.allclose(enc(x), ref, atol=1e-4, rtol=1e-4)
    with torch.no_grad():  # the cached path used in rollouts
        assert torch.allclose(enc(x), ref, atol=1e-4, rtol=1e-4)
        assert torch.allclose(enc(x), ref, atol=1e-4, rtol=1e-4)
    norm = enc.normalize(x)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    assert torch.allclose(norm, (x.permute(0, 3, 1, 2).float() / 255 - mean) / std, atol=1e-5)


def _obs(T, B, keys, seed=0):
    g = torch.Generator().manual_seed(seed)
    shapes = {"rgb": (80, 80, 3), "coarse_map": (80, 80, 3), "fine_map": (80, 80, 3)}
    out = {k: torch.randint(0, 256, (T, B, *shapes[k]), generator=g, dtype=torch.uint8) for k in keys if k != "bump"}
    out["bump"] = (torch.rand(T, B, 1, generator=g) < 0.3).float()
    return out


@pytest.mark.parametrize("variant, use_bump", [("map_rgb", False), ("rgb", True), ("map", False)])
def test_policy_shapes_and_sequence_equals_steps_with_resets(variant, use_bump):
    torch.manual_seed(0)
    cfg = ModelConfig(variant=variant, encoder="small", use_bump=use_bump)
    net = PolicyNet(cfg).eval()
    assert net.obs_keys == obs_keys(cfg)
    T, B = 7, 3
    obs = _obs(T, B, net.obs_keys)
    starts = torch.zeros(T, B, dtype=torch.bool)
    starts[0] = True
    starts[3, 1] = True  # env 1 starts a new episode mid-sequence
    h0 = torch.randn(1, B, 128)
    with torch.no_grad():
        logits, values, h = net.forward_sequence(obs, h0, starts)
        assert logits.shape == (T, B, 6) and values.shape == (T, B) and h.shape == (1, B, 128)
        hs = h0
        for t in range(T):
            lt, vt, hs = net.forward_step({k: v[t] for k, v in obs.items()}, hs, starts[t])
            assert torch.allclose(lt, logits[t], atol=1e-5) and torch.allclose(vt, values[t], atol=1e-5)
        assert torch.allclose(hs, h, atol=1e-5)
        # a reset means the hidden state before it does not matter
        _, _, h_other = net.forward_sequence(obs, torch.randn(1, B, 128), starts)
        assert torch.allclose(h_other, h, atol=1e-5)
    # the initial policy is near uniform (actor output gain 0.01)
    probs = torch.softmax(logits, -1)
    assert float((probs - 1 / 6).abs().max()) < 0.05


def test_policy_sizes_follow_the_paper():
    net = PolicyNet(ModelConfig(variant="map_rgb", encoder="resnet18"))
    assert net.encoders["rgb"].net.fc.in_features == 512 and net.encoders["rgb"].net.fc.out_features == 128
    assert net.fuse[0].in_features == 384 and net.fuse[0].out_features == 128
    assert net.gru.input_size == 128 and net.gru.hidden_size == 128 and net.gru.num_layers == 1
    assert [m.out_features for m in net.policy_head if isinstance(m, torch.nn.Linear)] == [32, 6]
    assert [m.out_features for m in net.value_head if isinstance(m, torch.nn.Linear)] == [32, 1]
    assert isinstance(net.fuse[1], torch.nn.ELU) and isinstance(net.policy_head[1], torch.nn.ELU)


def _checkpoint(tmp_path, variant="map_rgb", decisive=True):
    torch.manual_seed(3)
    cfg = ModelConfig(variant=variant, encoder="small")
    net = PolicyNet(cfg)
    with torch.no_grad():  # make the policy decisive so argmax and sampling differ visibly
        net.policy_head[-1].weight.mul_(300.0 if decisive else 1.0)
    path = tmp_path / "policy.pt"
    save_checkpoint(path, {"stage": "ppo", "model_config": cfg.model_dump(mode="json"), "rgb_size": 80, "model": net.state_dict()})
    return path, net


def _play(agent, path, steps=25, seed=0):
    env = ExploreNavEnv(houses=(str(path),), max_steps=steps)
    obs, info = env.reset(seed=seed)
    agent.reset(obs, info)
    actions = []
    for _ in range(steps):
        a = agent.act(obs)
        assert isinstance(a, int) and 0 <= a < 6
        actions.append(a)
        obs, *_ = env.step(a)
    env.close()
    return actions


def test_policy_agent_samples_and_argmaxes(tmp_path, two_rooms_path):
    path, net = _checkpoint(tmp_path)
    agent: Agent = PolicyAgent(path, seed=0)
    assert isinstance(agent.name, str) and agent.name
    a1 = _play(agent, two_rooms_path)
    assert a1 == _play(PolicyAgent(path, seed=0), two_rooms_path)  # same seed, same actions
    det = PolicyAgent(path, seed=0, deterministic=True)
    d1 = _play(det, two_rooms_path)
    assert d1 == _play(PolicyAgent(path, seed=5, deterministic=True), two_rooms_path)  # argmax ignores the seed
    # argmax agrees with the network run by hand
    env = ExploreNavEnv(houses=(str(two_rooms_path),), max_steps=5)
    obs, info = env.reset(seed=0)
    det.reset(obs, info)
    with torch.no_grad():
        batch = {k: torch.from_numpy(np.asarray(obs[k])[None]) for k in net.obs_keys}
        logits, _, _ = net.eval().forward_step(batch, net.initial_state(1), torch.tensor([True]))
    assert det.act(obs) == int(logits.argmax())
    samples = {tuple(_play(PolicyAgent(path, seed=s), two_rooms_path, steps=12)) for s in range(4)}
    assert len(samples) > 1  # sampling depends on the seed


def test_checkpoint_spec_picks_the_action_mode(tmp_path, two_rooms_path):
    from explorenav.agents import agent_label
    from explorenav.tasks.agents import make_agent

    path, _ = _checkpoint(tmp_path)
    assert not make_agent(str(path)).deterministic and not make_agent(f"{path}#sample").deterministic
    greedy = make_agent(f"{path}#argmax", seed=3)
    assert greedy.deterministic and _play(greedy, two_rooms_path) == _play(PolicyAgent(path, seed=0, deterministic=True), two_rooms_path)
    run = tmp_path / "run" / "ppo"
    run.mkdir(parents=True)
    (run / "last.pt").write_bytes(path.read_bytes())
    assert agent_label(str(run / "last.pt")) == "run-ppo-last"
    assert agent_label(f"{run / 'last.pt'}#argmax") == "run-ppo-last-argmax"
    with pytest.raises(ExploreNavError, match="unknown action mode 'greedy'"):
        make_agent(f"{path}#greedy")
    with pytest.raises(ExploreNavError, match="missing.pt: checkpoint not found"):
        make_agent(f"{tmp_path / 'missing.pt'}#argmax")


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_policy_agent_errors_are_one_line(tmp_path):
    with pytest.raises(ExploreNavError, match="no such file"):
        PolicyAgent(tmp_path / "missing.pt")
    bad = tmp_path / "corrupt.pt"
    bad.write_bytes(b"\x80\x04garbage")
    with pytest.raises(ExploreNavError) as err:
        PolicyAgent(bad)
    assert "not a readable checkpoint" in str(err.value) and "\n" not in str(err.value)
    path, _ = _checkpoint(tmp_path)
    (tmp_path / "truncated.pt").write_bytes(path.read_bytes()[:4000])
    with pytest.raises(ExploreNavError, match="corrupt or truncated") as err:
        PolicyAgent(tmp_path / "truncated.pt")
    assert "\n" not in str(err.value)
    torch.save({"format": 1, "hook": collections.OrderedDict, "code": Path("x")}, tmp_path / "objects.pt")
    with pytest.raises(ExploreNavError, match="objects other than tensors") as err:
        PolicyAgent(tmp_path / "objects.pt")
    assert "\n" not in str(err.value) and "weights_only" not in str(err.value)
    torch.save({"weights": torch.zeros(3)}, tmp_path / "foreign.pt")
    with pytest.raises(ExploreNavError, match="not an ExploreNav policy checkpoint"):
        PolicyAgent(tmp_path / "foreign.pt")
    path, _ = _checkpoint(tmp_path)
    data = torch.load(path, weights_only=True)
    data["model_config"]["variant"] = "rgb"  # weights of map_rgb, config of rgb
    torch.save(data, tmp_path / "mismatch.pt")
    with pytest.raises(ExploreNavError, match="do not fit"):
        PolicyAgent(tmp_path / "mismatch.pt")


def test_a_house_s_starts_played_side_by_side_match_one_at_a_time(tmp_path, two_rooms_path):
    """Evaluation plays a learned agent's episodes of one house in one batch (POLICY_BATCH): each episode's
    file equals the one its own PolicyAgent writes (one forward pass a step instead of one per episode)."""
    from explorenav.tasks.episodes import ensure_episode_set
    from explorenav.tasks.evaluate import job_groups, plan_jobs, run_group

    path, _ = _checkpoint(tmp_path, decisive=False)  # near-uniform: every action is the episode's own generator's draw
    houses = tmp_path / "houses"
    houses.mkdir()
    (houses / two_rooms_path.name).write_bytes(two_rooms_path.read_bytes())
    episodes = ensure_episode_set(tmp_path / "episodes.json", houses)
    batched = plan_jobs(str(path), episodes[:4], tmp_path / "a", runs=1, steps=30, etas=(0.0,), door_mode="open")
    single = plan_jobs(str(path), episodes[:4], tmp_path / "b", runs=1, steps=30, etas=(0.0,), door_mode="open")
    assert [len(g) for g in job_groups(batched)] == [4] and [len(g) for g in job_groups(plan_jobs("random", episodes[:4], tmp_path / "c", 1, 30, (0.0,), "open"))] == [1] * 4
    run_group(tuple(batched))
    for job in single:
        run_group((job,))
    files = [(Path(a.path).read_bytes(), Path(b.path).read_bytes()) for a, b in zip(batched, single)]
    assert all(a == b for a, b in files)
    assert len({json.loads(a)["trajectory"][-1][0] for a, _ in files}) > 1  # four different episodes
