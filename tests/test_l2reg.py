"""Unit tests of lesson 01's provided code (labkit.l2reg): data, stacked model, mini-batches, plots."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from labkit import l2reg


def test_labels_of_known_points():
    pts = np.array([[1, 2], [-3, 1], [2, -5], [-1, -1], [3, -3]], dtype=float)
    np.testing.assert_array_equal(l2reg.label("gtz", pts), [1, 0, 0, 0, 0])
    np.testing.assert_array_equal(l2reg.label("xor", pts), [0, 1, 1, 0, 1])
    with pytest.raises(ValueError, match="unknown labelling"):
        l2reg.label("and", pts)


def test_dataset_is_labelled_before_the_noise():
    ds = l2reg.make_dataset("xor", n=200, box=10, noise=2, seed=3)
    assert ds.x.shape == (200, 2) and ds.y.shape == (200,) and ds.x.dtype == torch.float32
    assert ds.x_clean.abs().max() <= 10
    np.testing.assert_array_equal(ds.y.numpy(), l2reg.label("xor", ds.x_clean.numpy()))
    shift = (ds.x - ds.x_clean).abs()
    assert shift.max() <= 2 + 1e-5 and shift.max() > 1.5  # uniform ±2 noise, really applied
    assert 0 < ds.n_flipped < 60  # some points end up across the boundary, most do not
    assert set(np.unique(ds.y.numpy())) == {0.0, 1.0}


def test_datasets_are_seeded():
    a, b = l2reg.make_dataset("gtz", seed=5), l2reg.make_dataset("gtz", seed=5)
    c = l2reg.make_dataset("gtz", seed=6)
    assert torch.equal(a.x, b.x) and torch.equal(a.y, b.y)
    assert not torch.equal(a.x, c.x)
    sets = l2reg.make_datasets(l2reg.L2Config(data_seed=7))
    assert list(sets) == ["gtz", "xor"] and not torch.equal(sets["gtz"].x, sets["xor"].x)


def test_heldout_grid_is_clean_and_balanced():
    grid = l2reg.heldout_grid(side=100, box=10)
    assert grid.x.shape == (10_000, 2) and grid.xs.shape == (100,)
    assert (grid.x != 0).all()  # no point on an axis: xor labels are unambiguous
    assert grid.x.abs().max() < 10
    np.testing.assert_allclose(grid.x[1].numpy(), [grid.xs[1], grid.xs[0]], rtol=1e-6)  # row-major layout
    for kind in l2reg.LABELLINGS:
        assert l2reg.label(kind, grid.x.numpy()).mean() == pytest.approx(0.5, abs=0.01)


def test_stacked_init_is_keras_like_and_seeded():
    model = l2reg.StackedMLP(seeds=[0, 0, 1], hidden=50)
    assert model.n_models == 3
    assert model.W1.shape == (3, 2, 50) and model.W2.shape == (3, 50, 1)
    assert torch.equal(model.W1[0], model.W1[1]) and not torch.equal(model.W1[0], model.W1[2])
    assert torch.count_nonzero(model.b1) == 0 and torch.count_nonzero(model.b2) == 0
    assert model.W1.abs().max() <= np.sqrt(6 / 52) and model.W2.abs().max() <= np.sqrt(6 / 51)
    assert model.penalised() == model.weights
    assert len(model.penalised(include_biases=True)) == 4


def test_forward_matches_each_models_sequential_copy():
    model = l2reg.StackedMLP(seeds=[0, 1, 2], hidden=8)
    with torch.no_grad():
        model.b1.normal_()
        model.b2.normal_()
    x = torch.randn(3, 5, 2, generator=torch.Generator().manual_seed(0))
    logits = model(x)
    assert logits.shape == (3, 5)
    for k in range(3):
        torch.testing.assert_close(logits[k], model.to_sequential(k)(x[k]).squeeze(-1))
    shared = torch.randn(7, 2)
    torch.testing.assert_close(model(shared)[1], model.to_sequential(1)(shared).squeeze(-1))
    proba = model.predict_proba(shared)
    assert not proba.requires_grad and ((proba > 0) & (proba < 1)).all()


def test_stacked_adam_training_equals_independent_training():
    """Summed loss + one Adam over the stacked tensors == K separate nn.Sequential + Adam runs."""
    datasets = {kind: l2reg.make_dataset(kind, n=40, seed=i) for i, kind in enumerate(l2reg.LABELLINGS)}
    stack = l2reg.stack_models(datasets, lams=[0.0, 0.5])
    model = l2reg.StackedMLP(seeds=[0, 0, 1, 1], hidden=10)
    singles = [model.to_sequential(k) for k in range(4)]
    opt = torch.optim.Adam(model.parameters(), lr=0.01, fused=True)
    single_opts = [torch.optim.Adam(net.parameters(), lr=0.01) for net in singles]
    batches = []
    gen = torch.Generator().manual_seed(0)
    for _ in range(5):
        for xb, yb in l2reg.minibatches(stack.x, stack.y, 16, gen):
            batches.append((xb, yb))
            loss = F.binary_cross_entropy_with_logits(model(xb), yb, reduction="none").mean(1)
            opt.zero_grad()
            loss.sum().backward()
            opt.step()
    for k, (net, single_opt) in enumerate(zip(singles, single_opts)):
        for xb, yb in batches:
            loss = F.binary_cross_entropy_with_logits(net(xb[k]).squeeze(-1), yb[k])
            single_opt.zero_grad()
            loss.backward()
            single_opt.step()
        trained = model.to_sequential(k)
        for p_single, p_stacked in zip(net.parameters(), trained.parameters()):
            torch.testing.assert_close(p_single, p_stacked, rtol=1e-5, atol=1e-6)
    # models 0 and 1 share data and start, and this loss has no λ: they must stay identical
    assert torch.equal(model.W1[0], model.W1[1]) and not torch.equal(model.W1[0], model.W1[2])


def test_minibatches_cover_the_epoch_with_a_shared_order():
    x = torch.arange(2 * 10 * 2, dtype=torch.float32).reshape(2, 10, 2)
    y = torch.arange(20, dtype=torch.float32).reshape(2, 10)
    batches = list(l2reg.minibatches(x, y, 4, torch.Generator().manual_seed(0)))
    assert [b[0].shape for b in batches] == [(2, 4, 2), (2, 4, 2), (2, 2, 2)]
    seen = torch.cat([yb for _, yb in batches], dim=1)
    assert sorted(seen[0].tolist()) == list(range(10))
    torch.testing.assert_close(seen[1], seen[0] + 10)  # model 1 sees the same indices in the same order
    torch.testing.assert_close(torch.cat([xb for xb, _ in batches], 1)[0, :, 0], 2 * seen[0])  # pairs kept
    again = list(l2reg.minibatches(x, y, 4, torch.Generator().manual_seed(0)))
    assert all(torch.equal(a[1], b[1]) for a, b in zip(batches, again))


def test_stack_models_layout():
    datasets = l2reg.make_datasets(l2reg.L2Config(n_train=30))
    stack = l2reg.stack_models(datasets, [0, 0.8, 8])
    assert stack.x.shape == (6, 30, 2) and stack.y.shape == (6, 30) and stack.lam.shape == (6,)
    assert stack.kinds == ["gtz"] * 3 + ["xor"] * 3
    assert torch.equal(stack.x[4], datasets["xor"].x)
    torch.testing.assert_close(stack.lam, torch.tensor([0, 0.8, 8] * 2))


def test_plots_draw_every_panel():
    cfg = l2reg.L2Config(n_train=30)
    datasets = l2reg.make_datasets(cfg)
    stack = l2reg.stack_models(datasets, cfg.lams)
    grid = l2reg.heldout_grid(side=20)
    model = l2reg.StackedMLP(seeds=range(6), hidden=5)
    fig = l2reg.plot_decision_regions(model.predict_proba(grid.x).numpy(), grid, stack, datasets, suptitle="t")
    assert len(fig.axes) == 6 and fig.axes[4].get_title() == "xor, λ = 0.8"
    axes = l2reg.plot_costs(np.linspace(1, 0.1, 12)[:, None].repeat(6, 1), stack)
    assert len(axes) == 2 and len(axes[1].get_lines()) == 3
    ax = l2reg.plot_dataset(datasets["xor"])
    assert "across the boundary" in ax.get_title()
    import matplotlib.pyplot as plt

    plt.close("all")


def test_results_table_html():
    rows = [{"dataset": "xor", "λ": 0.02, "held-out acc": 0.912345}, {"dataset": "<b>", "λ": 0.0, "held-out acc": 1.0}]
    out = l2reg.results_table_html(rows, caption="results")
    assert out.startswith("<table><caption>results</caption>") and out.count("<tr>") == 3
    assert "<th>held-out acc</th>" in out and "0.9123" in out and "&lt;b&gt;" in out
    assert l2reg.results_table_html([]) == "<table></table>"


def test_per_model_adamw_equals_torch_adamw():
    """Per-model decoupled decay == torch.optim.AdamW(weights: wd, biases: 0) run on each model alone."""
    ds = l2reg.make_dataset("xor", n=40, seed=0)
    stack = l2reg.stack_models({"xor": ds}, [0.0, 0.0])
    decays = [0.5, 3.0]
    model = l2reg.StackedMLP(seeds=[1, 1], hidden=10)
    singles = [l2reg.StackedMLP(seeds=[1], hidden=10) for _ in decays]
    opt = l2reg.PerModelAdamW(model, lr=0.01, weight_decay=decays)
    single_opts = [
        torch.optim.AdamW(
            [{"params": net.weights, "weight_decay": wd}, {"params": net.biases, "weight_decay": 0.0}], lr=0.01
        )
        for net, wd in zip(singles, decays)
    ]
    gen = torch.Generator().manual_seed(0)
    for _ in range(6):
        for xb, yb in l2reg.minibatches(stack.x, stack.y, 16, gen):
            opt.zero_grad()
            F.binary_cross_entropy_with_logits(model(xb), yb, reduction="none").mean(1).sum().backward()
            opt.step()
            for k, (net, single_opt) in enumerate(zip(singles, single_opts)):
                single_opt.zero_grad()
                F.binary_cross_entropy_with_logits(net(xb[k : k + 1]), yb[k : k + 1]).backward()
                single_opt.step()
    for k, net in enumerate(singles):
        for stacked, single in zip(model.parameters(), net.parameters()):
            torch.testing.assert_close(stacked[k], single[0], rtol=1e-5, atol=1e-6)
    assert model.W1[1].norm() < model.W1[0].norm()  # the larger decay shrank its weights more


def _exercise_namespace(nb):
    """The notebook's imports plus its exercise cells, executed (no experiments: fast)."""
    from labkit import contract

    setup = nb.cells[contract.setup_index(nb)].source.replace("labkit.setup(", "labkit.setup(quiet=True, ")
    ns = {}
    exec(setup, ns)
    for ex in contract.exercises(nb):
        exec(nb.cells[ex.index].source, ns)
    return ns


def test_public_checks_pass_on_the_solution_and_see_the_stubs():
    from pathlib import Path

    from labkit import contract
    from labkit.selfcheck import checks_for, run_checks

    nb = contract.read(Path(__file__).parents[1] / "solutions" / "01_l2_regularization.ipynb")
    names = [e.name for e in contract.exercises(nb)]
    assert set(checks_for("01_l2_regularization")) == set(names)  # every exercise has public checks
    solved, stubs = _exercise_namespace(nb), _exercise_namespace(contract.to_student(nb))
    for name in names:
        assert {r[1] for r in run_checks(name, solved, "01_l2_regularization")} == {"passed"}, name
        assert run_checks(name, stubs, "01_l2_regularization")[0][1] == "not-implemented", name
    wrong = dict(solved, l2_penalty=lambda params, lam, m: solved["l2_penalty"](params, lam, m) * 2)
    assert "failed" in {r[1] for r in run_checks("q1_l2_penalty", wrong, "01_l2_regularization")}


def test_check_cells_say_what_is_wrong_once(capsys):
    """Issue 36: an unwritten exercise is one line, a missing definition is named once, and no "Fix the first ✗"
    appears without a ✗."""
    from labkit.selfcheck import check

    def stub(*args, **kwargs):
        raise NotImplementedError("q1_l2_penalty is not written yet")

    globals()["l2_penalty"] = stub
    try:
        check("q1_l2_penalty", lesson="01_l2_regularization")
    finally:
        del globals()["l2_penalty"]
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and "not written yet" in out[0] and "✗" not in out[0], out
    check("q1_l2_penalty", lesson="01_l2_regularization")  # l2_penalty not defined in this module at all
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and "`l2_penalty` is not defined" in out[0] and "Fix" not in out[0], out
