"""Equations 6-8 and 10 against hand computation; step path == sequence path for every network."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from myocollab.force.config import NetConfig
from myocollab.force.nets import NETS, AngleGuidedAttention, NumpyStep, build_net
from myocollab.force.pipeline import lag_stack
from myocollab.force.training import eq10_loss, smoothness_penalty


def test_aga_matches_eq6_eq7_by_hand() -> None:
    torch.manual_seed(0)
    aga = AngleGuidedAttention(n_angles=2, n_nodes=2, hidden=3, logit_relu=True, self_loop_init=0.0)
    with torch.no_grad():
        aga.l1.weight.copy_(torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, -1.0]]))
        aga.l1.bias.copy_(torch.tensor([0.0, -0.5, 0.0]))
        aga.l2.weight.copy_(torch.eye(3))
        aga.l2.bias.zero_()
        aga.l3.weight.copy_(torch.tensor([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0]]))
        aga.l3.bias.copy_(torch.tensor([0.0, 0.0, 0.0, 0.0]))
    theta = torch.tensor([2.0, 1.0])
    # layer 1: relu([2, 0.5, 1]) = [2, 0.5, 1]; layer 2: same; layer 3: [2, 0.5, 1, -2] -> relu [2, 0.5, 1, 0]
    logits = np.array([[2.0, 0.5], [1.0, 0.0]])
    expect = np.exp(logits) / np.exp(logits).sum(axis=1, keepdims=True)
    got = aga(theta).detach().numpy()
    np.testing.assert_allclose(got, expect, rtol=1e-6)
    np.testing.assert_allclose(got.sum(axis=1), 1.0, rtol=1e-6)
    # without the outer ReLU the negative logit survives
    aga.logit_relu = False
    got2 = aga(theta).detach().numpy()
    logits2 = np.array([[2.0, 0.5], [1.0, -2.0]])
    np.testing.assert_allclose(got2[1], np.exp(logits2[1]) / np.exp(logits2[1]).sum(), rtol=1e-6)


def test_aga_without_angles_is_static_softmax() -> None:
    aga = AngleGuidedAttention(n_angles=0, n_nodes=3, hidden=4, logit_relu=True, self_loop_init=2.0)
    a = aga(torch.zeros(5, 0)).detach().numpy()
    assert a.shape == (5, 3, 3)
    e = np.exp(2.0)
    np.testing.assert_allclose(a[0], np.where(np.eye(3) > 0, e, 1.0) / (e + 2.0), rtol=1e-6)


def test_graph_conv_eq8_by_hand() -> None:
    net = build_net("aga-tgnn", 2, 1, 1, NetConfig(lag_d1=2, graph_dim=1, hidden_size=2, aga_hidden=2))
    with torch.no_grad():
        net.gconv.weight.copy_(torch.tensor([[1.0], [-1.0]]))
    adj = torch.tensor([[0.5, 0.5], [0.25, 0.75]])
    h = torch.tensor([[1.0, 3.0], [2.0, 0.0]])  # node 0: lags (1, 3); node 1: (2, 0)
    g = net.gconv(adj, h).detach().numpy()
    # A H = [[1.5, 1.5], [1.75, 0.75]]; @ W = [0, 1.0]; relu -> [0, 1.0]
    np.testing.assert_allclose(g[:, 0], [0.0, 1.0], atol=1e-7)


def test_eq10_smoothness_term_by_hand() -> None:
    a = torch.zeros(1, 3, 2, 2)
    a[0, 1] = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    a[0, 2] = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    # ||A1-A0||^2 = 2, ||A2-A1||^2 = 0 -> mean 1
    assert float(smoothness_penalty(a)) == pytest.approx(1.0)
    pred = torch.tensor([[[1.0], [2.0], [3.0]]])
    target = torch.tensor([[[0.0], [2.0], [5.0]]])
    loss, mse = eq10_loss(pred, target, a, smooth_lambda=0.5)
    assert float(mse) == pytest.approx(5.0 / 3.0)
    assert float(loss) == pytest.approx(5.0 / 3.0 + 0.5)
    assert float(smoothness_penalty(None)) == 0.0


def test_lag_stack_layout_and_edge_padding() -> None:
    x = np.arange(8.0).reshape(4, 2)  # rows (0,1), (2,3), (4,5), (6,7)
    h = lag_stack(x, 3)
    assert h.shape == (4, 2, 3)
    np.testing.assert_array_equal(h[0], [[0, 0, 0], [1, 1, 1]])
    np.testing.assert_array_equal(h[3], [[2, 4, 6], [3, 5, 7]])


@pytest.mark.parametrize("arch", sorted(NETS))
@pytest.mark.parametrize("n_angles", [0, 3])
def test_step_paths_equal_sequence_path(arch: str, n_angles: int) -> None:
    cfg = NetConfig(lag_d1=4, hidden_size=5, graph_dim=3, aga_hidden=6, num_layers=2, graph_activation="tanh")
    torch.manual_seed(1)
    net = build_net(arch, 3, n_angles, 2, cfg).double().eval()
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.3 * torch.randn_like(p))
    rng = np.random.default_rng(0)
    feats = rng.standard_normal((25, 3))
    ang = rng.standard_normal((25, n_angles))
    lag = torch.from_numpy(lag_stack(feats, 4)[None])
    with torch.no_grad():
        seq, _ = net(lag, torch.from_numpy(ang[None]))
        state = net.init_state()
        np_step = NumpyStep(net)
        np_state = np_step.init_state()
        for t in range(25):
            y, state = net.step(lag[0, t], torch.from_numpy(ang[t]), state)
            y2, np_state = np_step.step(lag[0, t].numpy(), ang[t], np_state)
            np.testing.assert_allclose(y.numpy(), seq[0, t].numpy(), atol=1e-12)
            np.testing.assert_allclose(y2, seq[0, t].numpy(), atol=1e-12)


def test_build_net_rejects_unknown_and_bad_config() -> None:
    with pytest.raises(ValueError, match="unknown network"):
        build_net("transformer", 6, 4, 3, NetConfig())
    with pytest.raises(ValueError, match="lag_d1"):
        NetConfig(lag_d1=0)
    with pytest.raises(ValueError, match="graph_activation"):
        NetConfig(graph_activation="gelu")


# ----------------------------------------------------------------------------- compiled LSTM cell
@pytest.mark.parametrize("n_in,hidden,layers", [(1, 1, 1), (5, 16, 1), (33, 24, 2), (8, 7, 3)])
def test_lstm_cell_equals_torch_lstm_on_random_inputs(n_in: int, hidden: int, layers: int) -> None:
    """The generic compiled cell (input vector -> h, c) against nn.LSTM: float64 to 1e-12, the
    float32 module to 1e-5, over 50 steps of random inputs (any input width)."""
    from myocollab.force.nets import lstm_cell

    torch.manual_seed(n_in * 100 + hidden)
    lstm = torch.nn.LSTM(n_in, hidden, num_layers=layers)
    xs = torch.randn(50, 1, n_in) * 2.0
    with torch.no_grad():
        y32, _ = lstm(xs)
        y64, _ = lstm.double()(xs.double())
    p = {k: v.detach().numpy().astype(np.float64) for k, v in lstm.named_parameters()}
    ws = [np.ascontiguousarray(np.concatenate([p[f"weight_ih_l{i}"], p[f"weight_hh_l{i}"]], axis=1)) for i in range(layers)]
    bs = [p[f"bias_ih_l{i}"] + p[f"bias_hh_l{i}"] for i in range(layers)]
    state = [(np.zeros(hidden), np.zeros(hidden)) for _ in range(layers)]
    out = []
    for t in range(xs.shape[0]):
        x = xs[t, 0].double().numpy().copy()
        for i in range(layers):
            h, c = state[i]
            h2, c2 = np.empty(hidden), np.empty(hidden)
            lstm_cell(ws[i], bs[i], x, h, c, h2, c2)
            state[i] = (h2, c2)
            x = h2
        out.append(x)
    got = np.array(out)
    np.testing.assert_allclose(got, y64[:, 0].numpy(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(got, y32[:, 0].numpy(), rtol=0, atol=1e-5)


@pytest.mark.parametrize("arch", ["aga-tgnn", "aga-tgnn-literal", "fixed-tgnn"])
@pytest.mark.parametrize("act", ["relu", "tanh", "elu", "identity"])
@pytest.mark.parametrize("n_angles", [0, 2])
def test_compiled_graph_encoder_equals_numpy_encoder(arch: str, act: str, n_angles: int) -> None:
    cfg = NetConfig(lag_d1=4, hidden_size=5, graph_dim=3, aga_hidden=6, num_layers=1, graph_activation=act)
    torch.manual_seed(2)
    net = build_net(arch, 4, n_angles, 2, cfg).double().eval()
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.5 * torch.randn_like(p))
    st = NumpyStep(net)
    rng = np.random.default_rng(1)
    for _ in range(20):
        lag, ang = rng.standard_normal((4, 4)) * 3, rng.standard_normal(n_angles) * 3
        np.testing.assert_allclose(st._encode_compiled(lag, ang), st.encode(lag, ang), rtol=1e-14, atol=1e-14)
    lag[1, 2] = np.nan  # a NaN reaches the same outputs in both forms
    with np.errstate(invalid="ignore"):
        np.testing.assert_array_equal(np.isnan(st._encode_compiled(lag, ang)), np.isnan(st.encode(lag, ang)))


@pytest.mark.parametrize("arch", sorted(NETS))
@pytest.mark.parametrize("n_angles,layers", [(0, 1), (3, 1), (3, 2)])
def test_whole_step_kernel_equals_the_separate_calls_bit_for_bit(arch: str, n_angles: int, layers: int) -> None:
    """Issue 14: the whole step (encoder, every LSTM layer, head) is one compiled call
    (``_net_step``: the encoder, cell and head kernels composed); outputs and carried state are
    those of the separate-call path (compiled encoder or numpy ``encode``, one ``lstm_cell`` call
    per layer, the ``_affine`` head) exactly, over a sequence of random steps."""
    cfg = NetConfig(lag_d1=3, hidden_size=7, graph_dim=2, aga_hidden=5, num_layers=layers)
    torch.manual_seed(4)
    net = build_net(arch, 4, n_angles, 3, cfg).double().eval()
    fused, split = NumpyStep(net), NumpyStep(net)
    split._fuse = False
    rng = np.random.default_rng(3)
    s_f, s_s = fused.init_state(), split.init_state()
    for _ in range(30):
        lag, ang = rng.standard_normal((4, 3)), rng.standard_normal(n_angles)
        y_f, s_f = fused.step(lag, ang, s_f)
        y_s, s_s = split.step(lag, ang, s_s)
        np.testing.assert_array_equal(y_f, y_s)
        for (h_f, c_f), (h_s, c_s) in zip(s_f, s_s, strict=True):
            np.testing.assert_array_equal(h_f, h_s)
            np.testing.assert_array_equal(c_f, c_s)


def test_whole_step_leaves_the_given_state_untouched() -> None:
    """``NumpyStep.step`` returns a new state; the one passed in (e.g. kept by a caller) is unchanged."""
    torch.manual_seed(5)
    net = build_net("aga-tgnn", 4, 2, 3, NetConfig(lag_d1=3, hidden_size=6, graph_dim=2, aga_hidden=4, num_layers=2))
    st = NumpyStep(net)
    rng = np.random.default_rng(0)
    s0 = [(rng.standard_normal(6), rng.standard_normal(6)) for _ in range(2)]
    keep = [(h.copy(), c.copy()) for h, c in s0]
    y1, _ = st.step(rng.standard_normal((4, 3)), rng.standard_normal(2), s0)
    for (h, c), (h0, c0) in zip(s0, keep, strict=True):
        np.testing.assert_array_equal(h, h0)
        np.testing.assert_array_equal(c, c0)


@pytest.mark.parametrize("noise", [0.0, 0.1])
def test_packed_weights_are_float32_only_when_exact(noise: float) -> None:
    """``packed_params`` stores the weight matrices as float32 when each is a float32 value (a
    float32-trained network), else as float64 (weights moved in float64); either way the step
    equals the separate-call path bit for bit."""
    torch.manual_seed(8)
    net = build_net("aga-tgnn", 4, 2, 3, NetConfig(lag_d1=3, hidden_size=6, graph_dim=2, aga_hidden=4, num_layers=2))
    net = net.double()
    with torch.no_grad():
        net.lstm.weight_hh_l1.add_(noise * torch.randn_like(net.lstm.weight_hh_l1))
    fused, split = NumpyStep(net), NumpyStep(net)
    split._fuse = False
    flags, vecs, mats, layout = fused.packed_params()
    assert mats.dtype == (np.float64 if noise else np.float32) and vecs.dtype == np.float64
    assert layout.shape == (14, 4) and mats.size + vecs.size == sum(a.size for a in fused.kernel_params()[1])
    rng = np.random.default_rng(2)
    s_f, s_s = fused.init_state(), split.init_state()
    for _ in range(10):
        lag, ang = rng.standard_normal((4, 3)), rng.standard_normal(2)
        y_f, s_f = fused.step(lag, ang, s_f)
        y_s, s_s = split.step(lag, ang, s_s)
        np.testing.assert_array_equal(y_f, y_s)


def test_whole_step_reads_the_state_it_is_given() -> None:
    """``NumpyStep.step`` reads a carried state straight from the array of the step that returned
    it; any other state (two streams alternating on one stepper, a state changed in place or
    rebuilt by the caller) is read as given: every output equals the separate-call path's."""
    torch.manual_seed(6)
    net = build_net("aga-tgnn", 4, 2, 3, NetConfig(lag_d1=3, hidden_size=6, graph_dim=2, aga_hidden=4, num_layers=2))
    fused, split = NumpyStep(net), NumpyStep(net)
    split._fuse = False
    rng = np.random.default_rng(1)
    sf, ss = [fused.init_state(), fused.init_state()], [split.init_state(), split.init_state()]
    for t in range(40):
        k = t % 2 if t < 20 else 0  # two streams alternating, then one
        lag, ang = rng.standard_normal((4, 3)), rng.standard_normal(2)
        if t == 25:  # the caller changes the carried state in place
            sf[0][1][0][:] = 0.5
            ss[0][1][0][:] = 0.5
        if t == 30:  # ... or passes an equal state in new arrays
            sf[0] = [(h.copy(), c.copy()) for h, c in sf[0]]
        y_f, sf[k] = fused.step(lag, ang, sf[k])
        y_s, ss[k] = split.step(lag, ang, ss[k])
        np.testing.assert_array_equal(y_f, y_s)
        for (h_f, c_f), (h_s, c_s) in zip(sf[k], ss[k], strict=True):
            np.testing.assert_array_equal(h_f, h_s)
            np.testing.assert_array_equal(c_f, c_s)


def test_a_deep_copied_step_reads_the_state_it_is_given() -> None:
    """A deep copy of a stepper and of the state it returned (copied views own their memory):
    a change made in place to the copied state is read by the copy's next step."""
    import copy

    torch.manual_seed(6)
    net = build_net("aga-tgnn", 4, 2, 3, NetConfig(lag_d1=3, hidden_size=6, graph_dim=2, aga_hidden=4, num_layers=2))
    fused, split = NumpyStep(net), NumpyStep(net)
    split._fuse = False
    rng = np.random.default_rng(1)
    lag, ang = rng.standard_normal((4, 3)), rng.standard_normal(2)
    _, state = fused.step(lag, ang, fused.init_state())
    other, s2 = copy.deepcopy((fused, state))
    s2[0][0][:] = 0.5
    np.testing.assert_array_equal(other.step(lag, ang, s2)[0], split.step(lag, ang, s2)[0])


@pytest.mark.parametrize("arch", ["lstm-only", "lstm", "deep-lstm"])
@pytest.mark.parametrize("n_angles", [0, 3])
def test_compiled_plain_encoder_equals_numpy_encoder(arch: str, n_angles: int) -> None:
    from myocollab.force.nets import _plain_encode

    torch.manual_seed(6)
    net = build_net(arch, 4, n_angles, 2, NetConfig(lag_d1=5, hidden_size=3, num_layers=1))
    st = NumpyStep(net)
    enc = st.kernel_params()[0][0]
    rng = np.random.default_rng(2)
    lag, ang = rng.standard_normal((4, 5)), rng.standard_normal(n_angles)
    ref = st.encode(lag, ang)
    out = np.full(ref.shape[0], np.nan)
    _plain_encode(enc, lag, ang, out)
    np.testing.assert_array_equal(out, ref)


@pytest.mark.parametrize("arch", ["aga-tgnn", "lstm", "deep-lstm"])
def test_compiled_step_equals_float32_torch_module_on_random_inputs(arch: str) -> None:
    """Issue 14: the compiled step built from a float32 network equals that network's own torch
    forward (``nn.LSTM``, float32) to 1e-5 over 100 random steps, and its float64 copy to 1e-12."""
    cfg = NetConfig(lag_d1=6, hidden_size=64, graph_dim=8, aga_hidden=32, num_layers=3 if arch == "deep-lstm" else 1)
    torch.manual_seed(7)
    net = build_net(arch, 6, 4, 3, cfg).eval()
    st = NumpyStep(net)
    rng = np.random.default_rng(8)
    feats, ang = rng.standard_normal((100, 6)) * 2, rng.standard_normal((100, 4)) * 2
    lag = lag_stack(feats, 6)
    with torch.no_grad():
        y32, _ = net(torch.from_numpy(lag[None]).float(), torch.from_numpy(ang[None]).float())
        y64, _ = net.double()(torch.from_numpy(lag[None]), torch.from_numpy(ang[None]))
    state, out = st.init_state(), []
    for t in range(100):
        y, state = st.step(lag[t], ang[t], state)
        out.append(y)
    got = np.array(out)
    np.testing.assert_allclose(got, y32[0].numpy(), rtol=0, atol=1e-5)
    np.testing.assert_allclose(got, y64[0].numpy(), rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- issue 14: the step's kernels
@pytest.mark.parametrize(
    "m,n,transposed", [(1, 1, False), (7, 5, False), (13, 3, False), (116, 256, False), (9, 6, True), (21, 7, True)]
)
def test_gemv_acc_is_the_ordered_sum(m: int, n: int, transposed: bool) -> None:
    """``_gemv_acc`` adds each output's products in ascending input order onto what ``out``
    holds: equal bit for bit to the plain Python loop of that sum (any layout, m not a multiple
    of the 4-input pass)."""
    from myocollab.force.nets import _gemv_acc

    rng = np.random.default_rng(m * 31 + n)
    wt = rng.standard_normal((n, m)).T if transposed else rng.standard_normal((m, n))
    v, out = rng.standard_normal(m), rng.standard_normal(n)
    expect = out.copy()
    for i in range(n):
        s = float(expect[i])
        for j in range(m):
            s = s + float(wt[j, i]) * float(v[j])
        expect[i] = s
    _gemv_acc(wt, v, out)
    np.testing.assert_array_equal(out, expect)


def test_lstm_tanh_against_libm() -> None:
    """The LSTM kernels' tanh (one exp(-2|v|), then arithmetic) is within 4.5e-16 of libm's
    ``math.tanh`` over |v| in [1e-20, 40], odd, exact at 0 and +-inf, NaN for NaN."""
    import math

    from myocollab.force.nets import _tanh

    mag = np.concatenate([np.logspace(-20, np.log10(40.0), 4000), np.random.default_rng(0).uniform(0, 3, 4000)])
    worst = 0.0
    for v in np.concatenate([mag, -mag]):
        got = _tanh(float(v))
        worst = max(worst, abs(got - math.tanh(v)))
        assert abs(got) <= 1.0
    assert worst <= 4.5e-16
    assert _tanh(0.0) == 0.0 and _tanh(math.inf) == 1.0 and _tanh(-math.inf) == -1.0
    assert _tanh(500.0) == 1.0 and _tanh(-500.0) == -1.0  # exp(-1000) underflows to 0: the sign survives
    assert math.copysign(1.0, _tanh(-0.0)) == -1.0
    assert math.isnan(_tanh(math.nan))
    assert _tanh(-0.7) == -_tanh(0.7)


def test_whole_step_kernel_allocates_nothing() -> None:
    """Issue 14: ``_net_step`` (encoder, LSTM, head) runs on the scratch it is given: numba's
    allocator counts no allocation during a step (the previous kernels: 16 per step of this two-layer net)."""
    import numba
    from numba.core.runtime import _nrt_python, rtsys

    from myocollab.force.nets import _net_step

    torch.manual_seed(9)
    net = build_net("aga-tgnn", 6, 4, 3, NetConfig(num_layers=2))
    st = NumpyStep(net)
    flags, arrays = st.kernel_params()
    rng = np.random.default_rng(4)
    lag, ang = rng.standard_normal((6, 6)), rng.standard_normal(4)
    hs, cs, work, y = np.zeros((2, 64)), np.zeros((2, 64)), np.zeros(st.n_scratch), np.empty(3)
    kern = _net_step.compiled()

    @numba.njit
    def steps(reps: int, *args: np.ndarray) -> None:  # called from compiled code: no boxing counted
        for _ in range(reps):
            kern(*args)

    args = (lag, ang, *flags, *arrays, hs, cs, work, y)
    steps(1, *args)  # compile
    _nrt_python.memsys_enable_stats()
    try:
        counts = []
        for reps in (1, 4):
            before = rtsys.get_allocation_stats().alloc
            steps(reps, *args)
            counts.append(rtsys.get_allocation_stats().alloc - before)
    finally:
        _nrt_python.memsys_disable_stats()
    assert counts[0] == counts[1]  # three more steps, no more allocations (the rest is the call's arguments)
    assert np.isfinite(y).all()
