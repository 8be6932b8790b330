"""Every registered method on every backbone and suite it applies to composes from one command line and takes an
update, writing its own diagnostic; a backbone a method's record leaves out (DrM's mechanism on SAC) is refused
with one sentence."""

import math

import pytest
import torch

from srl.agents import make_agent, methods
from srl.config import load_config
from srl.data.replay import Batch
from srl.envs import proprio_dim
from srl.errors import UserError

AGENTS = tuple(name for name in methods() if name != "drqv2")  # agent=none's first name (test_agent.py)
TASKS = ("dmc/walker_walk", "metaworld/pick-place", "adroit/door", "gym/sparse_pendulum")
SMALL = ["hidden_dim=32", "feature_dim=16", "batch_size=4"]


def overrides(agent, backbone, task):
    extra = ["proprio=false"] if backbone == "sac" and task.startswith("adroit") else []
    return [f"agent={agent}", f"backbone={backbone}", f"task={task}", *SMALL, *extra]


def observation(cfg):
    """The stacked observation's shape and dtype as the suite's env gives them: pixels are 3 channels a frame;
    the pendulum's 3-d state grows by 3 distractor dimensions per noise multiple above 1."""
    if cfg.obs == "pixels":
        return (3 * cfg.frame_stack, 84, 84), torch.uint8
    return (3 * cfg.noise_dims * cfg.frame_stack,), torch.float32


def random_batch(agent, cfg, obs_shape, dtype, action_dim, size=4):
    g = torch.Generator().manual_seed(0)

    def obs(*lead):
        if dtype == torch.uint8:
            return torch.randint(0, 256, (*lead, *obs_shape), dtype=dtype, generator=g)
        return torch.randn(*lead, *obs_shape, generator=g)

    window = agent.window
    hand = proprio_dim(cfg)
    return Batch(obs=obs(size), action=torch.rand(size, action_dim, generator=g) * 2 - 1,
                 reward=torch.rand(size, 1, generator=g), discount=torch.full((size, 1), 0.97), next_obs=obs(size),
                 window_obs=obs(size, window) if window else None,
                 window_action=torch.rand(size, window, action_dim, generator=g) * 2 - 1 if window else None,
                 window_reward=torch.rand(size, window, generator=g) if window else None,
                 window_mask=torch.ones(size, window) if window else None,
                 proprio=torch.randn(size, hand, generator=g) if hand else None,
                 next_proprio=torch.randn(size, hand, generator=g) if hand else None)


@pytest.mark.parametrize("task", [task if task in ("dmc/walker_walk", "gym/sparse_pendulum")
                                  else pytest.param(task, marks=pytest.mark.slow) for task in TASKS])
@pytest.mark.parametrize("backbone", ["drqv2", "sac"])
@pytest.mark.parametrize("agent_name", AGENTS)
def test_each_method_composes_and_updates_on_each_suite(agent_name, backbone, task):
    if backbone not in methods()[agent_name].backbones:
        with pytest.raises(UserError, match=f"agent={agent_name} runs on the .* backbone only: drop backbone={backbone}"):
            load_config(overrides(agent_name, backbone, task))
        return
    cfg = load_config(overrides(agent_name, backbone, task))
    assert (cfg.agent.name, cfg.backbone.name, cfg.task_name) == (agent_name, backbone, task)
    obs_shape, dtype = observation(cfg)
    action_dim = 4
    torch.manual_seed(0)
    agent = make_agent(cfg, obs_shape, dtype, action_dim, "cpu")
    before = [p.detach().clone() for p in agent.critic.parameters()]
    metrics = {}
    for step in (20_000, 20_001):  # SAC's actor steps every second update
        metrics.update(agent.update(random_batch(agent, cfg, obs_shape, dtype, action_dim), step))
    assert math.isfinite(float(metrics["critic_loss"])) and math.isfinite(float(metrics[methods()[agent_name].diagnostic]))
    assert any(not torch.equal(a, b) for a, b in zip(before, agent.critic.parameters()))
    if backbone == "drqv2" and task.startswith("adroit"):  # the presets fuse the hand state for every method
        assert any(name.startswith("fusion.state_encoder") for name in agent.actor.state_dict())
    action = agent.act(random_batch(agent, cfg, obs_shape, dtype, action_dim).obs[0].numpy(), step=20_002,
                       eval_mode=False, **({"proprio": torch.randn(proprio_dim(cfg)).numpy()}
                                           if proprio_dim(cfg) else {}))
    assert action.shape == (action_dim,) and abs(action).max() <= 1


def test_the_sac_backbone_asks_for_proprio_false_on_adroit():
    with pytest.raises(UserError, match="fuses no proprioception: pass proprio=false with backbone=sac"):
        load_config(["agent=srl", "backbone=sac", "task=adroit/door"])
