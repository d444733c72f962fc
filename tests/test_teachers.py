import math

import pytest
import torch
from tensordict import TensorDict

from vmts.cli import main
from vmts.evaluation.evaluate import EvalCfg, make_eval_env
from vmts.evaluation.policy import load_policy, load_train_cfg
from vmts.policies import MoETeacher, TSTeacher, gate_entropy, load_balance_loss
from vmts.policies.experts import AddAuxiliaryLoss, ExpertAttention, MixtureOfExperts
from vmts.training.checkpoint import CheckpointError
from vmts.training.config import preset
from vmts.training.methods import METHODS, get_method
from vmts.training.runner import Trainer

GAUSS = {"class_name": "GaussianDistribution", "init_std": 1.0}
GROUPS = ["policy", "privileged", "height_map", "terrain_type"]


def _obs(b: int = 64, seed: int = 0) -> TensorDict:
    g = torch.Generator().manual_seed(seed)
    types = torch.randint(0, 7, (b,), generator=g)
    return TensorDict(
        {
            "policy": torch.randn(b, 29, generator=g),
            "privileged": torch.randn(b, 13, generator=g),
            "height_map": torch.randn(b, 121, generator=g),
            "terrain_type": torch.nn.functional.one_hot(types, 7).float(),
        },
        batch_size=[b],
    )


def _moe(**kw) -> MoETeacher:
    torch.manual_seed(0)
    return MoETeacher(_obs(), {"actor": GROUPS}, "actor", 6, distribution_cfg=GAUSS, **kw)


def test_gate_weights_sum_to_one_and_shapes():
    m = _moe()
    obs = _obs(32, seed=1)
    gate = m.gate(obs)
    assert gate.shape == (32, 4) and (gate >= 0).all()
    torch.testing.assert_close(gate.sum(dim=1), torch.ones(32))
    assert m(obs).shape == (32, 6) and m.encode(obs).shape == (32, 32)
    ts = TSTeacher(_obs(), {"actor": GROUPS[:3]}, "actor", 6, distribution_cfg=GAUSS)
    assert ts(obs).shape == (32, 6) and ts.encode(obs).shape == (32, 32)  # z_T of the same size


def test_gradient_reaches_every_expert_and_the_gate():
    m = _moe()
    m.train()
    m.update_normalization(_obs(256, seed=2))
    m(_obs(128, seed=3)).square().sum().backward()
    for name, p in m.named_parameters():
        if name.startswith("distribution"):
            continue  # the std gets no gradient from the mean
        assert p.grad is not None and p.grad.abs().sum() > 0, f"no gradient reaches {name}"
    w = m.encoder.moe.experts[0].weight.grad  # [K, in, hidden]: every expert's own slice
    assert all(w[k].abs().sum() > 0 for k in range(4))


@pytest.mark.parametrize("hidden", [(), (8,), (8, 6)])
def test_mixture_is_the_gate_weighted_sum_of_each_experts_own_mlp(hidden):
    torch.manual_seed(0)
    moe = MixtureOfExperts(5, 3, encoding_dim=4, num_experts=3, expert_hidden_dims=hidden, category_prior_std=1.0)
    s, t = torch.randn(7, 5), torch.eye(3)[torch.tensor([0, 1, 2, 0, 1, 2, 0])]
    z, a = moe(s, t)
    layers = [m for m in moe.experts if hasattr(m, "weight")]
    expected = torch.zeros(7, 4)
    for k in range(3):  # expert k alone, layer by layer, as K separate nn.Linear stacks would compute it
        h = s
        for i, layer in enumerate(layers):
            h = h @ layer.weight[k] + layer.bias[k]
            h = torch.nn.functional.elu(h) if i < len(layers) - 1 else h
        torch.testing.assert_close(moe.expert_encodings(s)[:, k], h)
        expected += a[:, k : k + 1] * h
    torch.testing.assert_close(z, expected)


def test_load_balance_loss_hand_values():
    assert float(load_balance_loss(torch.tensor([[1.0, 0.0], [1.0, 0.0]]))) == pytest.approx(0.25)
    collapsed = torch.zeros(5, 4)
    collapsed[:, 2] = 1.0
    assert float(load_balance_loss(collapsed)) == pytest.approx((1 - 1 / 4) / 4)
    # per-sample one-hot gates that use every expert equally are balanced: specialization is allowed
    assert float(load_balance_loss(torch.eye(4))) == pytest.approx(0.0)
    assert float(gate_entropy(torch.full((1, 4), 0.25))[0]) == pytest.approx(math.log(4))
    assert float(gate_entropy(torch.eye(4))[0]) == pytest.approx(0.0, abs=1e-9)


def test_auxiliary_loss_adds_its_gradient():
    x = torch.tensor([1.0, 2.0], requires_grad=True)
    y = AddAuxiliaryLoss.apply(x * 3.0, (x**2).sum() * 0.5)
    y.sum().backward()
    torch.testing.assert_close(x.grad, torch.tensor([3.0 + 1.0, 3.0 + 2.0]))  # d(3x) + d(x^2 / 2)


def test_load_balancing_applies_only_in_training():
    m = _moe(load_balance_coef=0.1)
    m.train()
    m(_obs()).sum().backward()
    assert m.last_balance_loss is not None and float(m.last_balance_loss) >= 0.0
    m.eval()
    m.last_balance_loss = None
    with torch.no_grad():
        m(_obs())
    assert m.last_balance_loss is None


def test_expert_attention_is_multi_head_attention():
    torch.manual_seed(0)
    att = ExpertAttention(16, 4, num_tokens=4)
    ref = torch.nn.MultiheadAttention(16, 4, batch_first=True)
    with torch.no_grad():
        ref.in_proj_weight.copy_(torch.cat([att.q_proj.weight, att.k_proj.weight, att.v_proj.weight]))
        ref.in_proj_bias.copy_(torch.cat([att.q_proj.bias, att.k_proj.bias, att.v_proj.bias]))
        ref.out_proj.weight.copy_(att.out_proj.weight)
        ref.out_proj.bias.copy_(att.out_proj.bias)
    q = torch.randn(8, 16)
    tokens = att.tokens.unsqueeze(0).expand(8, -1, -1)
    expected, _ = ref(q[:, None], tokens, tokens)
    torch.testing.assert_close(att(q), expected[:, 0], rtol=1e-5, atol=1e-6)


def test_export_module_matches_the_model():
    m = _moe()
    m.update_normalization(_obs(256, seed=4))
    m.eval()
    obs = _obs(16, seed=5)
    flat = torch.cat([obs[g] for g in GROUPS], dim=-1)
    torch.testing.assert_close(m.as_jit()(flat), m(obs))


def test_every_method_is_registered_with_its_groups():
    assert set(METHODS) == {
        "blind",
        "ts_teacher",
        "vmts_teacher",
        "vmts_student",
        "vmts_student_no_bt",
        "vmts_student_no_moe",
        "ts_student",
        "pie",
    }
    assert get_method("pie").depth_frames == 2 and get_method("pie").algorithm == "EstimatorPPO"
    assert get_method("vmts_teacher").actor_groups == tuple(GROUPS)
    students = {n: (m.teacher_method, m.barlow_twins) for n, m in METHODS.items() if m.is_student}
    assert students == {
        "vmts_student": ("vmts_teacher", True),
        "vmts_student_no_bt": ("vmts_teacher", False),
        "vmts_student_no_moe": ("ts_teacher", True),
        "ts_student": ("ts_teacher", False),
    }
    with pytest.raises(ValueError, match="unknown method 'ppo_xl'; expected one of"):
        get_method("ppo_xl")


def _small_terrain(cfg):
    cfg.env.terrain.kind = "curriculum"
    cfg.env.terrain.num_levels, cfg.env.terrain.num_cols = 2, 7
    cfg.env.nthread = 1
    return cfg


@pytest.fixture(scope="module")
def vmts_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("vmts")
    cfg = _small_terrain(preset("smoke"))
    cfg.method = "vmts_teacher"
    t = Trainer(cfg, run_dir=run)
    policy = t.alg.get_policy()
    last = t.learn()
    t.close()
    return run, last, policy


def test_method_round_trip_rebuilds_the_same_model(vmts_run):
    run, last, trained = vmts_run
    cfg, data = load_train_cfg(last)
    assert cfg.method == "vmts_teacher" and data["method"] == "vmts_teacher"
    env = make_eval_env(cfg.env, EvalCfg(checkpoint=str(last), num_envs=4, duration_s=0.1))
    try:
        policy = load_policy(data, cfg, env)
        obs = env.get_observations()
        trained.eval()
        with torch.inference_mode():
            expected = trained(obs)
        assert torch.equal(policy(obs), expected)
    finally:
        env.close()
    header = (run / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "Gate/entropy" in header and any(h.startswith("Gate/") and h.endswith("/expert_3") for h in header)


def test_resume_with_another_method_is_refused(vmts_run, tmp_path):
    _, last, _ = vmts_run
    cfg = _small_terrain(preset("smoke"))
    cfg.method, cfg.resume = "ts_teacher", str(last)
    with pytest.raises(CheckpointError, match="is of method 'vmts_teacher', expected method 'ts_teacher'"):
        Trainer(cfg, run_dir=tmp_path)


def test_checkpoint_of_another_observation_layout_is_refused(vmts_run, tmp_path):
    _, last, _ = vmts_run
    cfg = _small_terrain(preset("smoke"))
    cfg.method, cfg.resume = "vmts_teacher", str(last)
    cfg.env.height_map.size_x = 7
    with pytest.raises(CheckpointError, match=r"env.height_map.size_x = 11 in the checkpoint, 7 asked"):
        Trainer(cfg, run_dir=tmp_path)  # resuming: the setting is named before any env is built
    cfg.resume = ""
    t = Trainer(cfg, run_dir=tmp_path)
    with pytest.raises(CheckpointError, match=r"observation group 'height_map' = \[height_map:121\], this env has "):
        t.load(last)  # loading into an env of another layout
    t.close()


def test_cli_names_an_unknown_method(capsys):
    assert main(["train", "--preset", "smoke", "--method", "bogus"]) == 2
    assert "unknown method 'bogus'" in capsys.readouterr().err


def test_resume_goes_on_from_the_saved_terrain_levels(vmts_run, tmp_path):
    _, last, _ = vmts_run
    saved = torch.load(last, weights_only=True)["terrain_levels"]
    cfg = _small_terrain(preset("smoke"))
    cfg.method, cfg.resume = "vmts_teacher", str(last)
    t = Trainer(cfg, run_dir=tmp_path)
    try:
        assert torch.equal(t.env.terrain.levels, saved)
    finally:
        t.close()


def test_plot_draws_gates_and_comparisons(vmts_run, tmp_path):
    from vmts.evaluation.curves import PlotCfg, gate_table, plot_curves, read_metrics

    run, _, _ = vmts_run
    plot_curves(PlotCfg(run=(str(run),), output=str(tmp_path / "lc.png")))
    assert (tmp_path / "lc.png").is_file() and (tmp_path / "lc_gates.png").is_file()  # nothing in the run
    plot_curves(PlotCfg(run=(str(run),)))
    assert (run / "learning_curve.png").is_file() and (run / "gates.png").is_file()
    types, rows = gate_table(read_metrics(run), window=1.0)
    assert types and all(abs(sum(r) - 1.0) < 1e-6 for r in rows)  # mean of distributions is one
    out = plot_curves(PlotCfg(run=(str(run), str(run)), labels=("a", "b"), output=str(tmp_path / "cmp.png")))
    assert out.is_file()
    with pytest.raises(ValueError, match="--labels gives 1 labels for 2 runs"):
        plot_curves(PlotCfg(run=(str(run), str(run)), labels=("a",)))


def test_bad_metrics_cell_names_file_line_and_column(tmp_path):
    from vmts.evaluation.curves import read_metrics

    (tmp_path / "metrics.csv").write_text("iteration,wall_s\n1,0.5\n2,oops\n")
    with pytest.raises(ValueError, match=r"metrics.csv' line 3, column 'wall_s': 'oops' is not a number"):
        read_metrics(tmp_path)


def test_resume_refuses_other_settings_and_restores_random_streams(vmts_run, tmp_path):
    _, last, _ = vmts_run
    data = torch.load(last, weights_only=True)
    cfg = _small_terrain(preset("smoke"))
    cfg.method, cfg.resume = "vmts_teacher", str(last)
    cfg.env.rewards.reward_set = "cpu"
    with pytest.raises(CheckpointError, match=r"these settings differ from it: env.rewards.reward_set"):
        Trainer(cfg, run_dir=tmp_path / "a")
    cfg.env.rewards.reward_set = "paper"
    t = Trainer(cfg, run_dir=tmp_path / "b")
    try:
        state = t.env.rng.get_state()
        assert all(torch.equal(state[k], data["rng_state"][k]) for k in state)
    finally:
        t.close()


def test_a_fresh_run_never_appends_to_another_runs_metrics(vmts_run):
    run, _, _ = vmts_run
    cfg = _small_terrain(preset("smoke"))
    with pytest.raises(ValueError, match="already holds a run's metrics.csv"):
        Trainer(cfg, run_dir=run)


@pytest.mark.filterwarnings("ignore:`torch.jit.script` is deprecated:DeprecationWarning")
def test_teacher_export_scripts():
    m = _moe()
    m.eval()
    scripted = torch.jit.script(m.as_jit())
    obs = _obs(8, seed=6)
    flat = torch.cat([obs[g] for g in GROUPS], dim=-1)
    torch.testing.assert_close(scripted(flat), m(obs))


def test_routing_mutual_information_hand_values():
    from vmts.policies.experts import routing_mutual_information

    half = torch.tensor([0.5, 0.5], dtype=torch.float64)
    own_expert = torch.tensor([[1.0, 0.0], [0.0, 1.0]], dtype=torch.float64)
    assert float(routing_mutual_information(own_expert, half)) == pytest.approx(math.log(2))
    same = torch.tensor([[0.7, 0.3], [0.7, 0.3]], dtype=torch.float64)
    assert float(routing_mutual_information(same, half)) == pytest.approx(0.0, abs=1e-12)
    # H([0.5, 0.5]) - H([0.8, 0.2]) = 0.693147 - 0.500402
    leaning = torch.tensor([[0.8, 0.2], [0.2, 0.8]], dtype=torch.float64)
    assert float(routing_mutual_information(leaning, half)) == pytest.approx(0.192745, abs=1e-6)


def test_gate_stats_measure_routing_over_the_papers_categories():
    from vmts.terrain import TERRAIN_TYPES
    from vmts.training.gate_stats import GateStats

    stats = GateStats(TERRAIN_TYPES, 4)
    types = torch.arange(7)  # one robot per type; categories plane, slope, slope, rough, stairs x 3
    gate = torch.eye(4)[torch.tensor([0, 1, 1, 2, 3, 3, 3])]  # each category its own expert
    stats.add(gate, types)
    out = stats.summary()
    share = torch.tensor([1, 2, 1, 3], dtype=torch.float64) / 7
    assert out["Gate/mutual_information"] == pytest.approx(float(-(share * share.log()).sum()))  # = H(T)
    assert [out[f"Gate/load/expert_{k}"] for k in range(4)] == pytest.approx(share.tolist())
    assert out["Gate/entropy"] == pytest.approx(0.0, abs=1e-9) and out["Gate/stairs_up/expert_3"] == 1.0
    stats.add(torch.full((7, 4), 0.25), types)  # the same mixture everywhere: no routing
    assert stats.summary()["Gate/mutual_information"] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="one category per type"):
        GateStats(TERRAIN_TYPES, 4, categories=(0, 1))


def _toy_routing(routing_coef: float, balance_coef: float, seed: int) -> float:
    """Train a 2-expert mixture where the right linear map depends on a 2-valued category; its I(T; E)."""
    from vmts.policies.experts import MixtureOfExperts, batch_routing_information

    torch.manual_seed(seed)
    moe = MixtureOfExperts(2, 2, 1, 2, expert_hidden_dims=(), gate_hidden_dims=(16,), gate_dim=8, num_heads=2)
    opt = torch.optim.Adam(moe.parameters(), lr=1e-2)
    maps = torch.tensor([[1.0, 2.0], [-2.0, 1.0]])  # y = maps[t] . x
    g = torch.Generator().manual_seed(seed)

    def batch(n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        x, t = torch.randn(n, 2, generator=g), torch.randint(0, 2, (n,), generator=g)
        return x, torch.nn.functional.one_hot(t, 2).float(), (x * maps[t]).sum(dim=1, keepdim=True)

    for _ in range(400):
        x, t, y = batch(256)
        z, gate = moe(x, t)
        loss = (z - y).square().mean() - routing_coef * batch_routing_information(gate, t)
        loss = loss + balance_coef * load_balance_loss(gate)
        opt.zero_grad()
        loss.backward()
        opt.step()
    x, t, _ = batch(2048)
    with torch.no_grad():
        return float(batch_routing_information(moe(x, t)[1], t))


@pytest.mark.slow  # trains toy gates for 400 steps each, over several seeds
def test_toy_gate_routes_by_category_with_the_routing_terms_and_may_collapse_without():
    seeds = (0, 2, 5)
    plain = [_toy_routing(0.0, 0.0, s) for s in seeds]
    routed = [_toy_routing(1.0, 1.0, s) for s in seeds]
    assert min(routed) > 0.65  # near log 2 = 0.693: each category its own expert, every seed
    assert min(plain) < 0.2  # without the terms some seed's gate gives both categories the same mixture


def test_routing_term_reaches_the_teachers_loss():
    grads = []
    for coef in (0.0, 1.0):
        m = _moe()
        m.routing_coef = coef
        m.train()
        (0.0 * m.get_latent(_obs(32))).sum().backward()  # no gradient but the auxiliary term's
        grads.append(m.encoder.moe.gate_logits.weight.grad)
    assert m.last_routing_information is not None
    assert -1e-6 <= float(m.last_routing_information) <= math.log(4)
    assert grads[0] is None or not grads[0].any()
    assert grads[1] is not None and grads[1].abs().sum() > 0  # -I(T; E) pushes the gate


def test_category_prior_adds_a_learned_logit_per_category_and_expert():
    from vmts.policies.experts import MixtureOfExperts

    torch.manual_seed(0)
    moe = MixtureOfExperts(5, 3, 2, 4, category_prior_std=1.0)
    s, t = torch.randn(6, 5), torch.eye(3)[torch.tensor([0, 1, 2, 0, 1, 2])]
    logits = moe.gate_logits(moe.attention(moe.gate_mlp(torch.cat([s, t], dim=-1))))
    prior = moe.category_prior.weight  # [K, C]
    assert torch.allclose(moe.gate(s, t), torch.softmax(logits + t @ prior.T, dim=-1), atol=1e-6)
    # the prior may read another view of t_p than g does (the teacher: g normalized, prior one-hot)
    assert torch.allclose(
        moe.gate(s, 3.0 * t, t),
        torch.softmax(
            moe.gate_logits(moe.attention(moe.gate_mlp(torch.cat([s, 3.0 * t], dim=-1)))) + t @ prior.T, dim=-1
        ),
        atol=1e-6,
    )
    assert MixtureOfExperts(5, 3, 2, 4).category_prior is None  # 0 = the paper's attention alone


def test_category_prior_makes_the_initial_gate_depend_on_the_category():
    from vmts.policies.experts import MixtureOfExperts, batch_routing_information

    s, t = torch.randn(4096, 20, generator=torch.Generator().manual_seed(1)), torch.eye(4)[torch.arange(4096) % 4]
    info = {}
    for std in (0.0, 1.0):
        torch.manual_seed(0)
        with torch.no_grad():
            info[std] = float(batch_routing_information(MixtureOfExperts(20, 4, category_prior_std=std).gate(s, t), t))
    assert info[0.0] < 1e-3 < 0.05 < info[1.0]  # without it the routing terms start on a flat I(T; E)


def test_checkpoints_from_before_the_papers_categories_keep_their_gate():
    from vmts.training.checkpoint import train_cfg_of

    old = train_cfg_of({"train_cfg": {"env": {}, "teacher": {}}, "method": "vmts_teacher"})
    assert old.env.terrain_categories == "types" and old.teacher.category_prior_std == 0.0
    stored = {"env": {"terrain_categories": "paper"}, "teacher": {"category_prior_std": 1.0}}
    new = train_cfg_of({"train_cfg": stored, "method": "vmts_teacher"})
    assert new.env.terrain_categories == "paper" and new.teacher.category_prior_std == 1.0
