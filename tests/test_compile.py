"""compile=true: the compiled update is the eager one (same draws, same numbers to ~1e-6), a changing exploration
std recompiles nothing, and compile=false is the eager update untouched.

CPU only, tiny networks (hidden 32, feature 16, batch 16, 9x32x32 frames) to keep Inductor's compile time down;
``fallback_random`` makes compiled code draw its random numbers with eager's ops, in eager's order. Every test
starts from a fresh Dynamo (``torch._dynamo.reset``): Adam's step is one code object for every optimiser, so a
few agents in one process would use up its recompile limit. Inductor's on-disk cache makes reruns faster.
"""

import math

import pytest
import torch
import torch._dynamo
import torch._inductor.config

from srl.agents import make_agent
from srl.agents.backbones.base import adam_options
from srl.config import load_config
from srl.data.replay import Batch
from srl.errors import UserError

SMALL = ["hidden_dim=32", "feature_dim=16", "batch_size=16"]
FRAMES, ACTIONS, BATCH = (9, 32, 32), 3, 16
MODULES = ("encoder", "actor", "critic", "critic_target", "objectives")


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """One intra-op thread: a 2-core machine shared with other work stalls OpenMP's barriers (updates 10x slower
    at times, eager and compiled alike); Inductor builds its kernels for the thread count in force."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(autouse=True)
def fresh_dynamo():
    torch._dynamo.reset()
    with torch._inductor.config.patch(fallback_random=True):
        yield
    torch._dynamo.reset()


def make(agent, compile, overrides=(), obs_shape=FRAMES, dtype=torch.uint8):
    torch.manual_seed(0)
    cfg = load_config([f"agent={agent}", *SMALL, f"compile={str(compile).lower()}", *overrides])
    return make_agent(cfg, obs_shape, dtype, ACTIONS, "cpu")


def batch(seed, obs_shape=FRAMES, dtype=torch.uint8, window=2):
    g = torch.Generator().manual_seed(seed)

    def obs(*lead):
        if dtype == torch.uint8:
            return torch.randint(0, 256, (*lead, *obs_shape), dtype=torch.uint8, generator=g)
        return torch.randn((*lead, *obs_shape), generator=g)

    return Batch(obs=obs(BATCH), action=torch.rand(BATCH, ACTIONS, generator=g) * 2 - 1,
                 reward=torch.rand(BATCH, 1, generator=g), discount=torch.full((BATCH, 1), 0.99 ** 3),
                 next_obs=obs(BATCH), window_obs=obs(BATCH, 1),
                 window_action=torch.rand(BATCH, window, ACTIONS, generator=g) * 2 - 1,
                 window_reward=torch.rand(BATCH, window, generator=g), window_mask=torch.ones(BATCH, window))


def compiled_frames():
    return torch._dynamo.utils.counters["frames"]["total"]


def graph_count():
    return torch._dynamo.utils.counters["stats"]["unique_graphs"]


def update(agent, b, step):
    torch.manual_seed(1000 + step)  # the same global draws for both agents: shifts, noise, permutations
    return agent.update(b, step)


@pytest.mark.parametrize("name, extra", [("drqv2", []), ("srl", []), ("dbc", []),  # DBC: its own step, after
                                         ("srl", ["srl.encoder_step=before"]),
                                         ("kemertas", [])])  # its defaults: the intrinsic reward, inverse dynamics
@pytest.mark.slow
def test_the_compiled_update_agrees_with_the_eager_one(name, extra):
    schedule = ["stddev_schedule=linear(1.0,0.1,20)", *extra]  # the std changes at every update
    eager, compiled = make(name, False, schedule), make(name, True, schedule)
    assert eager.compiled is None and compiled.compiled is not None
    frames_after_warmup = None
    for step in range(5):
        b = batch(step)
        expected, got = update(eager, b, step), update(compiled, b, step)
        assert list(got) == list(expected)  # the same metrics, in the same order
        for key, value in expected.items():
            assert got[key].dim() == 0 and got[key].dtype == value.dtype, key
            torch.testing.assert_close(got[key], value, rtol=1e-5, atol=1e-6, msg=key)
        if step == 1:
            frames_after_warmup = compiled_frames(), graph_count()
    assert (compiled_frames(), graph_count()) == frames_after_warmup, "a later update recompiled"
    for module in MODULES:
        for (key, p), q in zip(getattr(eager, module).named_parameters(), getattr(compiled, module).parameters()):
            # Per tensor: Adam's normalised step amplifies 1e-7 gradient differences on near-zero gradients. A bias
            # that starts at zero has a norm of a few steps, and an objective's own encoder step (DBC) gives it two
            # normalised steps an update: there, within 1% of one Adam step (lr 1e-4) is the same update.
            close = ((p - q).norm() / p.norm()).item() < 1e-5 or (p - q).abs().max().item() < 1e-6
            assert close, f"{module}.{key}"
    assert compiled.num_updates == eager.num_updates == 5
    for name, opt in eager.optimizers().items():
        steps = [float(s["step"]) for s in opt.state.values()]
        assert steps == [float(s["step"]) for s in compiled.optimizers()[name].state.values()] == [5.0] * len(steps)


@pytest.mark.slow
def test_a_changing_std_and_step_do_not_recompile():
    agent = make("drqv2", True, ["stddev_schedule=linear(1.0,0.1,300)"])
    b = batch(0)
    entropy = []
    # Python floats specialised, as Dynamo did by default before torch 2.6 (this project allows 2.2): a float std
    # would then compile a graph per value; the 0-d tensor compiles one.
    specialised = {"specialize_float": True} if hasattr(torch._dynamo.config, "specialize_float") else {}
    with torch._dynamo.config.patch(**specialised):
        for step in range(300):
            metrics = agent.update(b, step)
            entropy.append(metrics["actor_ent"].item())
            if step == 2:
                frames, graphs = compiled_frames(), graph_count()
    # Everything compiles in the first update (drqv2: 19 frames, 6 graphs with this torch); then never again.
    assert compiled_frames() == frames and graph_count() == graphs, "updates with a new std or step compiled again"
    # The std is an input of the compiled graphs, not a constant baked into them: the logged entropy of
    # N(mu, std) per action dimension, 1/2 log(2 pi e std^2), follows the schedule.
    for step in (0, 150, 299):
        std = agent.stddev(step)
        assert entropy[step] == pytest.approx(ACTIONS * (0.5 + 0.5 * math.log(2 * math.pi) + math.log(std)), rel=1e-5)


def test_compile_false_is_the_eager_update_with_todays_adam():
    agent = make("srl", False)
    assert agent.compiled is None
    reference = torch.optim.Adam([torch.zeros(1, requires_grad=True)], lr=1e-4).defaults
    for opt in agent.optimizers().values():
        for group in opt.param_groups:
            assert {k: v for k, v in group.items() if k != "params"} == reference
    frames = compiled_frames()
    agent.update(batch(0), 10)
    assert compiled_frames() == frames  # nothing went through Dynamo


def test_adam_options_by_device_and_switch():
    assert adam_options("cpu", True, True) == adam_options("cpu", True, False) == {}
    assert adam_options("cuda", False, True) == {}
    assert adam_options("cuda:0", True, False) == {"capturable": True, "fused": True}
    # A compiled step: the capturable foreach Adam, which Inductor fuses and CUDA graphs can record.
    assert adam_options("cuda", True, True) == {"capturable": True, "foreach": True}


@pytest.mark.slow
def test_checkpoints_move_between_eager_and_compiled_agents():
    eager, compiled = make("drqv2", False), make("drqv2", True)
    eager.update(batch(0), 10)  # eager Adam: fp32 step counts on the host
    compiled.load_state_dict(eager.state_dict())
    for opt in compiled.optimizers().values():
        for state in opt.state.values():
            assert state["step"].dtype == torch.float64 and float(state["step"]) == 1.0
    back = make("drqv2", False)
    back.load_state_dict(compiled.state_dict())
    for name, opt in back.optimizers().items():
        for p, q in zip(opt.state.values(), eager.optimizers()[name].state.values()):
            assert float(p["step"]) == float(q["step"]) and torch.equal(p["exp_avg"], q["exp_avg"])


@pytest.mark.parametrize("overrides", [["agent=drm"], ["agent=mico"], ["agent=revbis"], ["backbone=sac"],
                                       ["backbone=sac", "agent=srl"]])
def test_compile_refuses_the_mechanism_and_the_sac_backbone_in_one_sentence(overrides):
    with pytest.raises(UserError, match="compile=false") as error:
        load_config([*overrides, "compile=true"])
    assert str(error.value).count(". ") == 0
    if overrides[0] in ("agent=mico", "agent=revbis"):  # an objective is not called a mechanism with hooks
        assert "host-side" not in str(error.value) and "kemertas" in str(error.value)
