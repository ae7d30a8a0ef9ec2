"""The recurrent force networks: AGA-TGNN (Eq. 5-8), its two ablations, LSTM and Deep-LSTM.

Every network reads the same per-step inputs, normalised and at the model rate:

* ``lag`` -- shape (..., C, d1): H[t] of Eq. 8, the d1 most recent E_LPF amplitudes of each of
  the C muscle channels (oldest first, current last);
* ``ang`` -- shape (..., A): theta[t], the joint angles (A may be 0).

Each network turns them into one LSTM input vector per step (:meth:`ForceNet.encode`), runs an
``nn.LSTM`` over the sequence in training and batch prediction, and a hand-written LSTM cell over
*the same parameter tensors* for streaming (:meth:`ForceNet.step`): one set of weights, two
evaluation orders, checked equal by the tests.

================ ============================================= ================ =========
network          LSTM input per step                           angles           adjacency
================ ============================================= ================ =========
aga-tgnn         [flatten(sigma(A(theta) H W_g)), theta]       AGA + LSTM input A(theta)
aga-tgnn-literal flatten(sigma(A(theta) H W_g))                 through AGA only A(theta)
fixed-tgnn       [flatten(sigma(A H W_g)), theta]               concatenated     learned A
lstm-only        flatten(H) (the d1 lag stack of all channels)  none             none
lstm             [H[..., -1], theta] (current amplitudes)       concatenated     none
deep-lstm        [H[..., -1], theta], 3 stacked LSTM layers     concatenated     none
================ ============================================= ================ =========

``aga-tgnn`` reads section 4.2 ("the Fixed-Adjacency TGNN uses the same EMG and joint angle
inputs as the full AGA-TGNN"): theta guides the adjacency *and* enters the temporal model.
``aga-tgnn-literal`` is Eq. 8 as printed, where theta acts only through the row-stochastic A(theta);
such an A maps a common-mode input to itself, so a posture-dependent force that does not scale
with EMG (gravity holding, passive tissue) cannot be represented. The LSTM baseline takes EMG and
angles as section 4.3 says ("both models directly couple EMG and angle signals").
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from myocollab.force.config import NetConfig
from myocollab.jit import kernel, pack_arrays, view1, view2, view3

#: One (h, c) pair per LSTM layer, each of shape (hidden,).
State = list[tuple[torch.Tensor, torch.Tensor]]


def _activation(name: str) -> nn.Module:
    return {"relu": nn.ReLU(), "tanh": nn.Tanh(), "elu": nn.ELU(), "identity": nn.Identity()}[name]


class AngleGuidedAttention(nn.Module):
    """f_NN2 of Eq. 5: joint angles -> row-stochastic C x C adjacency (Eq. 6-7).

    ``A'[t] = ReLU(W3 ReLU(W2 ReLU(W1 theta + b1) + b2) + b3)``, reshaped to C x C, then a
    softmax over each row. The outer ReLU is the paper's; it clips negative logits to 0, so a row
    can only raise some connections above the others (never push one below the rest). Set
    ``logit_relu=False`` to drop it. With no angles (A = 0) there is nothing to attend to and the
    module holds one learned static logit matrix instead.

    The last bias starts at ``self_loop_init`` on the diagonal (0 elsewhere), so training starts
    from a graph that mostly keeps each muscle's own signal rather than from uniform averaging,
    which would make all nodes identical.
    """

    def __init__(self, n_angles: int, n_nodes: int, hidden: int, logit_relu: bool, self_loop_init: float):
        super().__init__()
        self.n_angles = n_angles
        self.n_nodes = n_nodes
        self.logit_relu = logit_relu
        eye = torch.eye(n_nodes) * self_loop_init
        if n_angles > 0:
            self.l1 = nn.Linear(n_angles, hidden)
            self.l2 = nn.Linear(hidden, hidden)
            self.l3 = nn.Linear(hidden, n_nodes * n_nodes)
            with torch.no_grad():
                self.l3.bias.copy_(eye.reshape(-1))
            self.static_logits = None
        else:
            self.static_logits = nn.Parameter(eye.clone())

    def logits(self, ang: torch.Tensor) -> torch.Tensor:
        """A'[t] of Eq. 6, shape (..., C, C)."""
        if self.static_logits is not None:
            return self.static_logits.expand(*ang.shape[:-1], self.n_nodes, self.n_nodes)
        z = torch.relu(self.l1(ang))
        z = torch.relu(self.l2(z))
        z = self.l3(z)
        if self.logit_relu:
            z = torch.relu(z)
        return z.reshape(*ang.shape[:-1], self.n_nodes, self.n_nodes)

    def forward(self, ang: torch.Tensor) -> torch.Tensor:
        """A[t] of Eq. 7: row-softmax of the logits, shape (..., C, C); rows sum to 1."""
        return torch.softmax(self.logits(ang), dim=-1)


class StaticAdjacency(nn.Module):
    """One learned row-stochastic adjacency for all postures (the fixed-adjacency ablation)."""

    def __init__(self, n_nodes: int, self_loop_init: float):
        super().__init__()
        self.n_nodes = n_nodes
        self.static_logits = nn.Parameter(torch.eye(n_nodes) * self_loop_init)

    def forward(self, ang: torch.Tensor) -> torch.Tensor:
        a = torch.softmax(self.static_logits, dim=-1)
        return a.expand(*ang.shape[:-1], self.n_nodes, self.n_nodes)


class GraphConv(nn.Module):
    """G = sigma(A H W_g) of Eq. 8: H (..., C, d1), A (..., C, C) -> G (..., C, graph_dim)."""

    def __init__(self, lag_d1: int, graph_dim: int, activation: str):
        super().__init__()
        self.weight = nn.Parameter(torch.empty(lag_d1, graph_dim))
        nn.init.xavier_uniform_(self.weight)
        self.act = _activation(activation)

    def forward(self, adj: torch.Tensor, lag: torch.Tensor) -> torch.Tensor:
        return self.act(torch.matmul(torch.matmul(adj, lag), self.weight))


class ForceNet(nn.Module):
    """Shared recurrent core: LSTM over encoded steps, then F_pred = W_f h + b_f (Eq. 8)."""

    #: Registry name of the architecture.
    arch: str = ""

    def __init__(self, n_in: int, n_forces: int, cfg: NetConfig):
        super().__init__()
        self.cfg = cfg
        self.lstm = nn.LSTM(n_in, cfg.hidden_size, cfg.num_layers, batch_first=True)
        self.head = nn.Linear(cfg.hidden_size, n_forces)

    # -- to be provided by each architecture
    def encode(self, lag: torch.Tensor, ang: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Per-step LSTM input (..., n_in) and the adjacency (..., C, C) or None."""
        raise NotImplementedError

    def forward(
        self, lag: torch.Tensor, ang: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Sequence path.

        Parameters
        ----------
        lag : Tensor, shape (B, T, C, d1)
        ang : Tensor, shape (B, T, A)

        Returns
        -------
        force : Tensor, shape (B, T, K), normalised units
        adjacency : Tensor, shape (B, T, C, C), or None
        """
        x, adj = self.encode(lag, ang)
        h, _ = self.lstm(x)
        return self.head(h), adj

    def init_state(self) -> State:
        """Zero (h, c) for every layer (start of a recording)."""
        p = self.head.weight
        z = torch.zeros(self.cfg.hidden_size, dtype=p.dtype, device=p.device)
        return [(z, z) for _ in range(self.cfg.num_layers)]

    def step(self, lag: torch.Tensor, ang: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        """One model-rate step with the LSTM's own parameters (streaming path).

        Parameters
        ----------
        lag : Tensor, shape (C, d1)
        ang : Tensor, shape (A,)
        state : list of (h, c)

        Returns
        -------
        force : Tensor, shape (K,), normalised units
        state : the new (h, c) per layer
        """
        x, _ = self.encode(lag, ang)
        new: State = []
        for layer, (h, c) in enumerate(state):
            w_ih = getattr(self.lstm, f"weight_ih_l{layer}")
            w_hh = getattr(self.lstm, f"weight_hh_l{layer}")
            b_ih = getattr(self.lstm, f"bias_ih_l{layer}")
            b_hh = getattr(self.lstm, f"bias_hh_l{layer}")
            gates = torch.matmul(w_ih, x) + torch.matmul(w_hh, h) + (b_ih + b_hh)
            i, f, g, o = gates.chunk(4)
            c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
            h = torch.sigmoid(o) * torch.tanh(c)
            new.append((h, c))
            x = h
        return torch.matmul(self.head.weight, x) + self.head.bias, new

    def adjacency(self, ang: torch.Tensor) -> torch.Tensor | None:
        """A[t] for angles (..., A), or None for networks without a graph."""
        return None


class AGATGNN(ForceNet):
    """AGA-TGNN (Eq. 5-8): the adjacency follows the joint angles, which also enter the LSTM."""

    arch = "aga-tgnn"
    #: Whether theta is concatenated to the LSTM input (section 4.2's reading) besides guiding A.
    angles_in_lstm: bool = True

    def __init__(self, n_channels: int, n_angles: int, n_forces: int, cfg: NetConfig):
        extra = n_angles if self.angles_in_lstm else 0
        super().__init__(n_channels * cfg.graph_dim + extra, n_forces, cfg)
        self.aga = AngleGuidedAttention(n_angles, n_channels, cfg.aga_hidden, cfg.logit_relu, cfg.self_loop_init)
        self.gconv = GraphConv(cfg.lag_d1, cfg.graph_dim, cfg.graph_activation)

    def encode(self, lag: torch.Tensor, ang: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        adj = self.aga(ang)
        g = self.gconv(adj, lag).flatten(-2)
        return (torch.cat([g, ang], dim=-1) if self.angles_in_lstm else g), adj

    def adjacency(self, ang: torch.Tensor) -> torch.Tensor | None:
        return self.aga(ang)


class AGATGNNLiteral(AGATGNN):
    """AGA-TGNN with Eq. 8 as printed: theta acts only through the adjacency A(theta)."""

    arch = "aga-tgnn-literal"
    angles_in_lstm = False


class FixedTGNN(ForceNet):
    """Fixed-adjacency TGNN: one learned A for every posture; angles join the LSTM input."""

    arch = "fixed-tgnn"

    def __init__(self, n_channels: int, n_angles: int, n_forces: int, cfg: NetConfig):
        super().__init__(n_channels * cfg.graph_dim + n_angles, n_forces, cfg)
        self.adj = StaticAdjacency(n_channels, cfg.self_loop_init)
        self.gconv = GraphConv(cfg.lag_d1, cfg.graph_dim, cfg.graph_activation)

    def encode(self, lag: torch.Tensor, ang: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        adj = self.adj(ang)
        g = self.gconv(adj, lag).flatten(-2)
        return torch.cat([g, ang], dim=-1), adj

    def adjacency(self, ang: torch.Tensor) -> torch.Tensor | None:
        return self.adj(ang)


class LSTMOnly(ForceNet):
    """TGNN without the GNN: the LSTM reads the flattened d1 lag stack of all channels, no angles."""

    arch = "lstm-only"

    def __init__(self, n_channels: int, n_angles: int, n_forces: int, cfg: NetConfig):
        super().__init__(n_channels * cfg.lag_d1, n_forces, cfg)

    def encode(self, lag: torch.Tensor, ang: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        return lag.flatten(-2), None


class PlainLSTM(ForceNet):
    """LSTM baseline: one layer on [current C-channel amplitudes, angles] per step, no lag stack."""

    arch = "lstm"

    def __init__(self, n_channels: int, n_angles: int, n_forces: int, cfg: NetConfig):
        super().__init__(n_channels + n_angles, n_forces, cfg)

    def encode(self, lag: torch.Tensor, ang: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        return torch.cat([lag[..., -1], ang], dim=-1), None


class DeepLSTM(ForceNet):
    """Deep-LSTM baseline (after Xie et al.): stacked LSTMs on [amplitudes, angles] per step."""

    arch = "deep-lstm"

    def __init__(self, n_channels: int, n_angles: int, n_forces: int, cfg: NetConfig):
        super().__init__(n_channels + n_angles, n_forces, cfg)

    def encode(self, lag: torch.Tensor, ang: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        return torch.cat([lag[..., -1], ang], dim=-1), None


#: Architecture name -> network class.
NETS: dict[str, type[ForceNet]] = {
    cls.arch: cls for cls in (AGATGNN, AGATGNNLiteral, FixedTGNN, LSTMOnly, PlainLSTM, DeepLSTM)
}


def build_net(arch: str, n_channels: int, n_angles: int, n_forces: int, cfg: NetConfig) -> ForceNet:
    """Instantiate the network ``arch`` (weights drawn from torch's current RNG)."""
    if arch not in NETS:
        raise ValueError(f"unknown network {arch!r}; choose one of {sorted(NETS)}")
    net: ForceNet = NETS[arch](n_channels, n_angles, n_forces, cfg)  # type: ignore[call-arg,arg-type]
    return net


class NumpyStep:
    """The streaming step of a :class:`ForceNet` in float64 NumPy (same weights, same math).

    ``ForceNet.step`` costs ~0.3 ms per call in eager torch on this class of CPU (op dispatch
    dominates for these tiny tensors); the same arithmetic on NumPy arrays takes a fraction of
    that. Built from a trained network's parameters; the tests check it against both
    ``ForceNet.forward`` (``nn.LSTM``) and ``ForceNet.step``.
    """

    def __init__(self, net: ForceNet):
        self.arch = net.arch
        self.cfg = net.cfg
        p = {k: v.detach().to(torch.float64).cpu().numpy().copy() for k, v in net.named_parameters()}
        self.layers = []
        for layer in range(self.cfg.num_layers):
            # one matrix [W_ih | W_hh] acting on [x; h]: a single mat-vec per layer
            w = np.ascontiguousarray(np.concatenate([p[f"lstm.weight_ih_l{layer}"], p[f"lstm.weight_hh_l{layer}"]], axis=1))
            self.layers.append((w, p[f"lstm.bias_ih_l{layer}"] + p[f"lstm.bias_hh_l{layer}"]))
        self.w_f = p["head.weight"]
        self.b_f = p["head.bias"]
        self.hidden = self.cfg.hidden_size
        self._cell: Any = lstm_cell  # compiles on first use; warm_up() binds the compiled one
        acts: dict[str, Callable[[np.ndarray], np.ndarray]] = {
            "relu": lambda z: np.maximum(z, 0.0),
            "tanh": np.tanh,
            "elu": lambda z: np.where(z > 0, z, np.expm1(np.minimum(z, 0.0))),
            "identity": lambda z: z,
        }
        self.act = acts[self.cfg.graph_activation]
        self.w_g = p.get("gconv.weight")
        self.static = None
        self.mlp = None
        if self.arch in ("aga-tgnn", "aga-tgnn-literal"):
            if "aga.static_logits" in p:
                self.static = _row_softmax(p["aga.static_logits"])
            else:
                self.mlp = [(p[f"aga.l{i}.weight"], p[f"aga.l{i}.bias"]) for i in (1, 2, 3)]
                self.n_nodes = int(round(np.sqrt(p["aga.l3.bias"].shape[0])))
        elif self.arch == "fixed-tgnn":
            self.static = _row_softmax(p["adj.static_logits"])
        # the graph encoders run compiled (_graph_encode); the others are one slice/concatenation
        self._graph = self.arch in ("aga-tgnn", "aga-tgnn-literal", "fixed-tgnn")
        self._with_ang = self.arch != "aga-tgnn-literal"
        self._act_code = ("relu", "tanh", "elu", "identity").index(self.cfg.graph_activation)
        self._graph_kernel: Any = _graph_encode
        self._head_kernel: Any = _affine
        self._work: np.ndarray | None = None  # the kernels' scratch (n_scratch; internal, reused)
        self._fuse = True  # the whole step in one compiled call (False: encoder, cells, head separately)
        self._empty1, self._empty2 = np.zeros(0), np.zeros((0, 0))
        self._net_kernel: Any = _net_step_packed
        self._params: tuple[tuple[Any, ...], tuple[np.ndarray, ...]] | None = None
        self._packed: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None  # packed_params()
        # the last state step() returned: its (2, L, H) array and its list's (h, c) tuples
        self._ret: tuple[np.ndarray, tuple[tuple[np.ndarray, np.ndarray], ...]] | None = None
        self._n_out = int(self.w_f.shape[0])

    def __getstate__(self) -> dict[str, Any]:
        """For ``copy.deepcopy``: the copy forgets the last returned state (``_ret``), whose
        ``(h, c)`` views a copy would detach from their array, so its first :meth:`step` reads
        the state it is given."""
        return {**self.__dict__, "_ret": None}

    def adjacency(self, ang: np.ndarray) -> np.ndarray:
        if self.static is not None:
            return self.static
        assert self.mlp is not None
        (w1, b1), (w2, b2), (w3, b3) = self.mlp
        z = np.maximum(w1 @ ang + b1, 0.0)
        z = np.maximum(w2 @ z + b2, 0.0)
        z = w3 @ z + b3
        if self.cfg.logit_relu:
            z = np.maximum(z, 0.0)
        return _row_softmax(z.reshape(self.n_nodes, self.n_nodes))

    def encode(self, lag: np.ndarray, ang: np.ndarray) -> np.ndarray:
        """LSTM input of one step from lag (C, d1) and ang (A,)."""
        if self.arch == "aga-tgnn":
            return np.concatenate([self.act(self.adjacency(ang) @ lag @ self.w_g).reshape(-1), ang])
        if self.arch == "aga-tgnn-literal":
            return self.act(self.adjacency(ang) @ lag @ self.w_g).reshape(-1)
        if self.arch == "fixed-tgnn":
            return np.concatenate([self.act(self.static @ lag @ self.w_g).reshape(-1), ang])
        if self.arch == "lstm-only":
            return lag.reshape(-1)
        if self.arch in ("lstm", "deep-lstm"):
            return np.concatenate([lag[:, -1], ang])
        raise ValueError(f"unknown architecture {self.arch!r}")

    def init_state(self) -> list[tuple[np.ndarray, np.ndarray]]:
        z = np.zeros(self.hidden)
        return [(z, z) for _ in self.layers]

    def step(
        self, lag: np.ndarray, ang: np.ndarray, state: list[tuple[np.ndarray, np.ndarray]]
    ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        """One step: lag (C, d1), ang (A,), state -> (force (K,) normalised, new state).

        The LSTM layers run in the compiled :func:`lstm_cell` (equal to ``nn.LSTM`` to ~1e-15 in
        float64; tested), whatever the encoder puts into the LSTM input vector. By default the
        whole step (encoder, every layer, head) is one compiled call, :func:`_net_step`, the
        kernel the streaming estimator's chunk kernel also calls; ``_fuse = False`` runs the
        encoder, the cells and the head as separate calls (the reference it is tested against).
        """
        if self._fuse:
            return self._step_whole(lag, ang, state)
        x = self._encode_compiled(lag, ang) if self._graph else np.ascontiguousarray(self.encode(lag, ang), dtype=np.float64)
        cell = self._cell
        new = []
        for (w, b), (h, c) in zip(self.layers, state, strict=True):
            h_new, c_new = np.empty(self.hidden), np.empty(self.hidden)
            cell(w, b, x, h, c, h_new, c_new)
            new.append((h_new, c_new))
            x = h_new
        *_, w_ft, b_f = self.kernel_params()[1]
        y = np.empty(self.w_f.shape[0])
        self._head_kernel(w_ft, x, b_f, y)  # W_f h + b_f, the fused step's head kernel
        return y, new

    def _encode_compiled(self, lag: np.ndarray, ang: np.ndarray) -> np.ndarray:
        """:meth:`encode` of the graph networks in one compiled call (equal to it to ~1e-15; tested)."""
        c, d1 = lag.shape
        n_g = self.w_g.shape[1]  # type: ignore[union-attr]  # graph models only (w_g set)
        out = np.empty(c * n_g + (ang.shape[0] if self._with_ang else 0))
        lag = np.ascontiguousarray(lag, dtype=np.float64)
        ang = np.ascontiguousarray(ang, dtype=np.float64)
        (_, use_mlp, logit_relu, act, with_ang), arrays = self.kernel_params()
        w1t, b1, w2t, b2, w3t, b3, static, w_g = arrays[:8]
        self._graph_kernel(use_mlp, w1t, b1, w2t, b2, w3t, b3, static, logit_relu, ang, lag, w_g, act, with_ang,
                           out, self._scratch()[self.n_lstm_in + 4 * self.hidden :])
        return out

    @property
    def n_scratch(self) -> int:
        """Length of the scratch vector :func:`_net_step` takes: the LSTM input (I), the gate
        pre-activations (4H), and for the graph encoders the MLP's three outputs and ``A @ lag``
        (C * d1)."""
        n = self.n_lstm_in + 4 * self.hidden
        if self._graph:
            c = self.static.shape[0] if self.static is not None else self.n_nodes
            n += c * self.cfg.lag_d1
            if self.mlp is not None:
                n += sum(b.shape[0] for _, b in self.mlp)
        return n

    def _scratch(self) -> np.ndarray:
        """This stepper's scratch vector (:attr:`n_scratch`), allocated once."""
        if self._work is None:
            self._work = np.zeros(self.n_scratch)
        return self._work

    def kernel_params(self) -> tuple[tuple[Any, ...], tuple[np.ndarray, ...]]:
        """The network for :func:`_net_step`, built once: ``(flags, arrays)`` with flags
        ``(enc, use_mlp, logit_relu, act, with_ang)`` and arrays ``(w1t, b1, w2t, b2, w3t, b3,
        static, w_g, w0t, b0, wrt, br, w_ft, b_f)`` (C-contiguous float64; unused ones empty; the
        order :func:`_unpack_net` reads from a ``pack_arrays`` buffer).

        ``enc``: 0 graph encoder (:func:`_graph_encode`), 1 the flattened lag stack, 2 the current
        amplitudes and the angles (:func:`_plain_encode`). Every matrix that multiplies a vector
        is stored transposed, (inputs, outputs), the layout :func:`_gemv_acc` reads: ``w1t ..
        w3t`` the angle MLP's, ``w0t`` the first LSTM layer's ``[W_ih | W_hh]^T`` (I + H, 4H) and
        ``b0`` its ``b_ih + b_hh``, ``wrt, br`` the other layers' stacked, shapes (L - 1, 2H, 4H)
        and (L - 1, 4H), ``w_ft`` the head's ``W_f^T`` (H, K).
        """
        if self._params is None:
            e1, e2 = self._empty1, self._empty2
            mlp = self.mlp if self.mlp is not None else [(e2, e1)] * 3
            (w1, b1), (w2, b2), (w3, b3) = ((w.T, b) for w, b in mlp)
            hsz = self.hidden
            (w0, b0), rest = self.layers[0], self.layers[1:]
            w0 = w0.T
            wr = np.stack([w.T for w, _ in rest]) if rest else np.zeros((0, 2 * hsz, 4 * hsz))
            br = np.stack([b for _, b in rest]) if rest else np.zeros((0, 4 * hsz))
            enc = 0 if self._graph else (1 if self.arch == "lstm-only" else 2)
            if enc and self.arch not in ("lstm-only", "lstm", "deep-lstm"):
                raise ValueError(f"unknown architecture {self.arch!r}")
            flags = (enc, self.mlp is not None, bool(self.cfg.logit_relu), self._act_code, self._with_ang)
            arrays = (w1, b1, w2, b2, w3, b3, self.static if self.static is not None else e2,
                      self.w_g if self.w_g is not None else e2, w0, b0, wr, br, self.w_f.T, self.b_f)
            self._params = flags, tuple(np.ascontiguousarray(v, dtype=np.float64) for v in arrays)
        return self._params

    #: Positions, in :meth:`kernel_params`' arrays, of the weight matrices (the rest: biases and
    #: the static adjacency, a softmax of the weights).
    _MATRICES = (0, 2, 4, 7, 8, 10, 12)

    def packed_params(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`kernel_params` as the packed kernels take them, built once: ``(flags, vecs, mats,
        layout)``.

        ``flags`` (5,) int64; ``mats`` the weight matrices (``w1t, w2t, w3t, w_g, w0t, wrt, w_ft``)
        one after the other, as float32 when every one of them is exactly a float32 value (a
        network trained in float32, whose float64 copy only widens them), else float64;
        ``vecs`` (float64) the biases (``b0``, ``br`` are sums ``b_ih + b_hh`` rounded in float64)
        and the static adjacency; ``layout`` (14, 4) int64, one
        :func:`myocollab.jit.pack_arrays` row per array in :meth:`kernel_params`' order, its
        offset into ``mats`` for a matrix, into ``vecs`` otherwise (:func:`_unpack_net`).

        Float32 storage gives the same numbers bit for bit (each product widens the weight to
        float64 exactly, then multiplies and adds in float64 as before) with half the weight
        memory to read per step (129 KB of matrices instead of 258 KB for the default AGA-TGNN,
        6 channels and 4 angles).
        """
        if self._packed is None:
            flags, arrays = self.kernel_params()
            mats = [arrays[i] for i in self._MATRICES]
            vecs = [a for i, a in enumerate(arrays) if i not in self._MATRICES]
            m_flat, m_layout = pack_arrays(mats)
            v_flat, v_layout = pack_arrays(vecs)
            if np.array_equal(m_flat.astype(np.float32), m_flat):
                m_flat = m_flat.astype(np.float32)
            rows_m, rows_v = iter(m_layout), iter(v_layout)
            layout = np.array([next(rows_m) if i in self._MATRICES else next(rows_v) for i in range(len(arrays))])
            self._packed = (np.array(flags, dtype=np.int64), v_flat, m_flat, layout)
        return self._packed

    @property
    def n_lstm_in(self) -> int:
        """I, the width of the first LSTM layer's input vector."""
        return int(self.layers[0][0].shape[1] - self.hidden)

    def _step_whole(
        self, lag: np.ndarray, ang: np.ndarray, state: list[tuple[np.ndarray, np.ndarray]]
    ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
        """:meth:`step` in one compiled call (:func:`_net_step_packed`: the encoder, cell and head
        kernels composed; equal to the separate calls bit for bit, tested).

        The new state is one fresh (2, L, H) array (``h`` rows, then ``c`` rows; the returned
        list holds views of it), written by the kernel from the old one, which is left as it
        was. When ``state`` holds the very ``(h, c)`` tuples the previous call returned (the
        usual loop), the kernel reads that call's array directly (views share its memory, so
        its values are the state's); any other state is first copied into one array.
        """
        packed = self._packed if self._packed is not None else self.packed_params()
        ret = self._ret
        if ret is not None and len(state) == len(ret[1]) and all(map(operator.is_, state, ret[1])):
            src = ret[0]
        else:  # one copy of the given state (element assignment: ~1 us less than np.array of a nested list)
            src = np.empty((2, len(state), self.hidden))
            for i, (h, c) in enumerate(state):
                src[0, i] = h
                src[1, i] = c
        hc = np.empty(src.shape)
        y = np.empty(self._n_out)
        lag = np.ascontiguousarray(lag, dtype=np.float64)
        ang = np.ascontiguousarray(ang, dtype=np.float64)
        self._net_kernel(lag, ang, *packed, src, hc, self._scratch(), y)
        h_all, c_all = hc[0], hc[1]
        new = [(h_all[i], c_all[i]) for i in range(len(state))]  # (h, c) row views per layer
        self._ret = (hc, tuple(new))
        return y, new

    def warm_up(self) -> None:
        """Compile (or load from the on-disk cache) the kernels now, not in the first step."""
        self._cell = lstm_cell.compiled()
        self._graph_kernel = _graph_encode.compiled()
        self._head_kernel = _affine.compiled()
        self._net_kernel = _net_step_packed.compiled()


@kernel
def _gemv_acc(wt: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - numba
    """``out += wt.T @ v`` in place: ``out[i] += sum_j wt[j, i] * v[j]``, shapes wt (m, n), v (m,),
    out (n,); the matrix is stored transposed, (inputs, outputs).

    Each output's products are added one after the other in ascending ``j``, the order of the
    written sum (four inputs per pass over ``out``, still in that order); the inner loop runs over
    the outputs, contiguous in ``wt``'s rows, so LLVM vectorises across ``i`` without
    reassociating any sum (``fastmath`` off). No BLAS call, nothing allocated. (Eight inputs per
    pass were measured, issue 14: 17% faster on the 116 x 256 product alone, no difference in
    the whole step, so not kept.)
    """
    m, n = wt.shape
    j = 0
    while j + 4 <= m:
        a0, a1, a2, a3 = v[j], v[j + 1], v[j + 2], v[j + 3]
        for i in range(n):
            out[i] = (((out[i] + wt[j, i] * a0) + wt[j + 1, i] * a1) + wt[j + 2, i] * a2) + wt[j + 3, i] * a3
        j += 4
    while j < m:
        a0 = v[j]
        for i in range(n):
            out[i] = out[i] + wt[j, i] * a0
        j += 1


@kernel
def _affine(wt: np.ndarray, v: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - numba
    """``out = wt.T @ v + b``: :func:`_gemv_acc` from zero, then the bias (wt (m, n), v (m,), b and out (n,))."""
    for i in range(out.shape[0]):
        out[i] = 0.0
    _gemv_acc(wt, v, out)
    for i in range(out.shape[0]):
        out[i] = out[i] + b[i]


@kernel
def _graph_encode(
    use_mlp: bool,
    w1t: np.ndarray,
    b1: np.ndarray,
    w2t: np.ndarray,
    b2: np.ndarray,
    w3t: np.ndarray,
    b3: np.ndarray,
    static: np.ndarray,
    logit_relu: bool,
    ang: np.ndarray,
    lag: np.ndarray,
    w_g: np.ndarray,
    act: int,
    with_ang: bool,
    out: np.ndarray,
    work: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested against NumpyStep.encode)
    """LSTM input of a graph network, :meth:`NumpyStep.encode` in one call: the adjacency
    (Eq. 5-7 from the angles through the MLP, or the static one), ``act(A @ lag @ W_g)``
    flattened row-major, then the angles when ``with_ang``. ``act``: 0 relu, 1 tanh, 2 elu,
    3 identity.

    The MLP's matrices come transposed (``w1t`` (A, h1), ``w2t`` (h1, h2), ``w3t`` (h2, C * C),
    as :meth:`NumpyStep.kernel_params` stores them); every product is :func:`_gemv_acc`'s
    ordered sum. ``work`` (at least h1 + h2 + C * C + C * d1 when ``use_mlp``, else C * d1) is
    scratch; nothing is allocated. The softmax is numpy's form: one global shift by the largest
    logit, then each row divided by its sum.
    """
    c, d1 = lag.shape
    n_g = w_g.shape[1]
    if use_mlp:
        n1, n2, n3 = b1.shape[0], b2.shape[0], b3.shape[0]
        z1, z2, z3 = work[:n1], work[n1 : n1 + n2], work[n1 + n2 : n1 + n2 + n3]
        _affine(w1t, ang, b1, z1)
        for k in range(n1):
            z1[k] = 0.0 if z1[k] < 0.0 else z1[k]  # NaN propagates, as np.maximum
        _affine(w2t, z1, b2, z2)
        for k in range(n2):
            z2[k] = 0.0 if z2[k] < 0.0 else z2[k]
        _affine(w3t, z2, b3, z3)
        if logit_relu:
            for k in range(n3):
                z3[k] = 0.0 if z3[k] < 0.0 else z3[k]
        shift = z3.max()
        for k in range(n3):
            z3[k] = np.exp(z3[k] - shift)
        for r in range(c):
            s = 0.0
            for k in range(c):
                s += z3[r * c + k]
            for k in range(c):
                z3[r * c + k] = z3[r * c + k] / s
        adj = z3.reshape((c, c))
        m1 = work[n1 + n2 + n3 : n1 + n2 + n3 + c * d1]
    else:
        adj = static
        m1 = work[: c * d1]
    for r in range(c):
        row = m1[r * d1 : (r + 1) * d1]  # (A @ lag)[r] = lag^T A[r]
        for k in range(d1):
            row[k] = 0.0
        _gemv_acc(lag, adj[r], row)
        dst = out[r * n_g : (r + 1) * n_g]  # (A @ lag @ W_g)[r] = W_g^T (A @ lag)[r]
        for k in range(n_g):
            dst[k] = 0.0
        _gemv_acc(w_g, row, dst)
        for k in range(n_g):
            v = dst[k]
            if act == 0:
                v = 0.0 if v < 0.0 else v  # NaN propagates, as np.maximum
            elif act == 1:
                v = np.tanh(v)
            elif act == 2:
                v = v if v > 0.0 else np.expm1(v)
            dst[k] = v
    if with_ang:
        base = c * n_g
        for k in range(ang.shape[0]):
            out[base + k] = ang[k]


@kernel
def _tanh_exp(v: float) -> float:  # pragma: no cover - compiled by numba (tested through _tanh)
    """First half of tanh(v): ``exp(-2|v|)`` carrying the sign of ``v`` (NaN stays NaN)."""
    return math.copysign(np.exp(-2.0 * abs(v)), v)


@kernel
def _tanh_finish(s: float) -> float:  # pragma: no cover - compiled by numba (tested through _tanh)
    """Second half of tanh(v) from ``s = _tanh_exp(v)``: ``sign(s) (1 - |s|) / (1 + |s|)``.

    ``(1 - a) / (1 + a)`` with ``a = exp(-2|v|)`` is tanh|v| exactly in real arithmetic; in
    float64 it is within 4.5e-16 (absolute) of libm's ``tanh`` (tested over |v| in
    [1e-20, 40], and +-1 beyond, where the exp underflows), the relative error growing only for |v| below ~1e-3, where the absolute error
    is what an LSTM state sees. Unlike libm's ``tanh``, it is one ``exp`` plus arithmetic, so a
    loop of them vectorises around the calls.
    """
    a = abs(s)
    return math.copysign((1.0 - a) / (1.0 + a), s)  # the sign bit, also of an underflowed -0.0


@kernel
def _tanh(v: float) -> float:  # pragma: no cover - compiled by numba (tested against np.tanh)
    """tanh as the LSTM kernels compute it: :func:`_tanh_finish` of :func:`_tanh_exp` (for tests)."""
    return _tanh_finish(_tanh_exp(v))


@kernel
def _lstm_layer(
    wt: np.ndarray, b: np.ndarray, x: np.ndarray, h: np.ndarray, c: np.ndarray, h_out: np.ndarray,
    c_out: np.ndarray, g: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested against nn.LSTM through lstm_cell)
    """One step of a generic LSTM layer (PyTorch's gate order i, f, g, o), batch 1, float64,
    nothing allocated.

    Parameters
    ----------
    wt : ndarray, shape (I + H, 4H)
        ``[W_ih | W_hh]^T`` of the layer (any layout; C-contiguous is the fast one).
    b : ndarray, shape (4H,)
        ``b_ih + b_hh``.
    x : ndarray, shape (I,)
        The layer's input vector (any I).
    h, c : ndarray, shape (H,)
        Previous hidden and cell state.
    h_out, c_out : ndarray, shape (H,)
        Receive the new state; they may be ``h`` and ``c`` themselves (every gate is computed
        before any of them is written).
    g : ndarray, shape (4H,)
        Scratch: the gate pre-activations ``W_ih x + W_hh h`` (one ordered sum over ``[x; h]``,
        :func:`_gemv_acc`), then ``+ b``, then their exponentials.

    The gates are ``sigmoid(v) = 1 / (1 + exp(-v))`` (libm's ``exp``) and tanh through one
    ``exp(-2|v|)`` (:func:`_tanh_finish`: within 4.5e-16 of libm's ``tanh``, and cheaper, since
    the arithmetic around the ``exp`` calls vectorises; the step's time split, measured:
    ``docs/results/bench_kernels_ab_i14.md``).
    """
    n_in = x.shape[0]
    hsz = h.shape[0]
    for i in range(4 * hsz):
        g[i] = 0.0
    _gemv_acc(wt[:n_in], x, g)
    _gemv_acc(wt[n_in:], h, g)
    for i in range(4 * hsz):
        g[i] = g[i] + b[i]
    # the libm calls in loops of their own, the arithmetic around them in loops LLVM vectorises:
    # sigmoid(v) = 1 / (1 + exp(-v)); tanh(v) from exp(-2|v|) (_tanh_exp, _tanh_finish)
    for k in range(2 * hsz):
        g[k] = np.exp(-g[k])
    for k in range(3 * hsz, 4 * hsz):
        g[k] = np.exp(-g[k])
    for k in range(2 * hsz, 3 * hsz):
        g[k] = _tanh_exp(g[k])
    for j in range(hsz):
        c_out[j] = (1.0 / (1.0 + g[hsz + j])) * c[j] + (1.0 / (1.0 + g[j])) * _tanh_finish(g[2 * hsz + j])
    for j in range(hsz):
        g[2 * hsz + j] = _tanh_exp(c_out[j])
    for j in range(hsz):
        h_out[j] = (1.0 / (1.0 + g[3 * hsz + j])) * _tanh_finish(g[2 * hsz + j])


@kernel
def lstm_cell(
    w: np.ndarray, b: np.ndarray, x: np.ndarray, h: np.ndarray, c: np.ndarray, h_out: np.ndarray, c_out: np.ndarray
) -> None:  # pragma: no cover - compiled by numba (tested against nn.LSTM)
    """One step of a generic LSTM layer (PyTorch's gate order i, f, g, o), batch 1, float64:
    :func:`_lstm_layer` on ``w.T`` with its gate scratch allocated here (the same arithmetic,
    bit for bit, as the whole-step kernel's).

    ``w`` is ``[W_ih | W_hh]`` untransposed, shape (4H, I + H); ``b, x, h, c, h_out, c_out`` are
    :func:`_lstm_layer`'s parameters of those names.
    """
    _lstm_layer(w.T, b, x, h, c, h_out, c_out, np.empty(w.shape[0]))


@kernel
def _plain_encode(enc: int, lag: np.ndarray, ang: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - numba
    """LSTM input of the networks without a graph, :meth:`NumpyStep.encode` in one call:
    ``enc`` 1 (lstm-only) the lag stack (C, d1) flattened row-major; 2 (lstm, deep-lstm) the
    current amplitudes ``lag[:, -1]`` then the angles."""
    c, d1 = lag.shape
    if enc == 1:
        for r in range(c):
            for k in range(d1):
                out[r * d1 + k] = lag[r, k]
    else:
        for r in range(c):
            out[r] = lag[r, d1 - 1]
        for k in range(ang.shape[0]):
            out[c + k] = ang[k]


@kernel
def _net_step(
    lag: np.ndarray,
    ang: np.ndarray,
    enc: int,
    use_mlp: bool,
    logit_relu: bool,
    act: int,
    with_ang: bool,
    w1t: np.ndarray,
    b1: np.ndarray,
    w2t: np.ndarray,
    b2: np.ndarray,
    w3t: np.ndarray,
    b3: np.ndarray,
    static: np.ndarray,
    w_g: np.ndarray,
    w0t: np.ndarray,
    b0: np.ndarray,
    wrt: np.ndarray,
    br: np.ndarray,
    w_ft: np.ndarray,
    b_f: np.ndarray,
    hs: np.ndarray,
    cs: np.ndarray,
    work: np.ndarray,
    y: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested against the separate calls and torch)
    """One whole step of any :class:`ForceNet`: encoder -> every LSTM layer -> head, in place,
    nothing allocated.

    ``lag`` (C, d1) and ``ang`` (A,) normalised; the network's arrays as
    :meth:`NumpyStep.kernel_params` gives them; ``hs``/``cs`` (L, H) hold the state and are
    overwritten with the new one; ``work`` (:attr:`NumpyStep.n_scratch`) is scratch: the LSTM
    input ``x`` (I), the gate pre-activations (4H), then the graph encoder's; ``y`` (K,) receives
    ``W_f h + b_f`` (normalised force). The encoder (:func:`_graph_encode` or
    :func:`_plain_encode`), :func:`_lstm_layer` and the head (:func:`_affine`) are called, not
    copied.
    """
    hsz = hs.shape[1]
    n_in = w0t.shape[0] - hsz
    x, g = work[:n_in], work[n_in : n_in + 4 * hsz]
    if enc == 0:
        _graph_encode(use_mlp, w1t, b1, w2t, b2, w3t, b3, static, logit_relu, ang, lag, w_g, act, with_ang, x,
                      work[n_in + 4 * hsz :])
    else:
        _plain_encode(enc, lag, ang, x)
    _lstm_layer(w0t, b0, x, hs[0], cs[0], hs[0], cs[0], g)
    for layer in range(1, hs.shape[0]):
        _lstm_layer(wrt[layer - 1], br[layer - 1], hs[layer - 1], hs[layer], cs[layer], hs[layer], cs[layer], g)
    _affine(w_ft, hs[hs.shape[0] - 1], b_f, y)


@kernel
def _net_step_packed(
    lag: np.ndarray,
    ang: np.ndarray,
    flags: np.ndarray,
    vecs: np.ndarray,
    mats: np.ndarray,
    layout: np.ndarray,
    hc_in: np.ndarray,
    hc_out: np.ndarray,
    work: np.ndarray,
    y: np.ndarray,
) -> None:  # pragma: no cover - compiled by numba (tested through NumpyStep.step)
    """:func:`_net_step` with the network in four arrays, what :meth:`NumpyStep.step` calls from
    Python (where every argument costs its unboxing, ~0.14 us an array: 10 instead of 25).

    ``flags``, ``vecs``, ``mats``, ``layout``: :meth:`NumpyStep.packed_params`
    (:func:`_unpack_net` from entry 0); ``hc_in`` (2, L, H): the state, ``h`` of every layer
    then ``c``, read only; ``hc_out`` (2, L, H) receives it, then the step runs on it in place;
    ``work`` and ``y`` as for :func:`_net_step`.
    """
    for r in range(2):
        for layer in range(hc_in.shape[1]):
            for k in range(hc_in.shape[2]):
                hc_out[r, layer, k] = hc_in[r, layer, k]
    _net_step(lag, ang, flags[0], flags[1] != 0, flags[2] != 0, flags[3], flags[4] != 0,
              *_unpack_net(vecs, mats, layout, 0), hc_out[0], hc_out[1], work, y)


@kernel
def _unpack_net(vecs: np.ndarray, mats: np.ndarray, layout: np.ndarray, k: int) -> Any:  # pragma: no cover - numba
    """The arrays of :meth:`NumpyStep.kernel_params` from entries ``k, k + 1, ...`` of a layout
    in :meth:`NumpyStep.packed_params`' form (views: the matrices of ``mats``, the rest of
    ``vecs``), as a tuple in the same order."""
    return (
        view2(mats, layout, k), view1(vecs, layout, k + 1),  # w1, b1
        view2(mats, layout, k + 2), view1(vecs, layout, k + 3),  # w2, b2
        view2(mats, layout, k + 4), view1(vecs, layout, k + 5),  # w3, b3
        view2(vecs, layout, k + 6), view2(mats, layout, k + 7),  # static, w_g
        view2(mats, layout, k + 8), view1(vecs, layout, k + 9),  # w0, b0
        view3(mats, layout, k + 10), view2(vecs, layout, k + 11),  # wr, br
        view2(mats, layout, k + 12), view1(vecs, layout, k + 13),  # w_f, b_f
    )


def _row_softmax(z: np.ndarray) -> np.ndarray:
    # one global shift guards against overflow; softmax is invariant to it row by row
    e = np.exp(z - z.max())
    return e / e.sum(axis=-1, keepdims=True)
