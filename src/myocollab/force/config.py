"""Frozen configuration of the force stage: network shape and training schedule.

The estimators take these values as keyword hyperparameters (scikit-learn style) and build the
configs at :meth:`fit` time, so an invalid value fails before any data is touched, with a
message naming the field.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

#: Activations allowed for sigma of Eq. 8.
GRAPH_ACTIVATIONS: tuple[str, ...] = ("relu", "tanh", "elu", "identity")


@dataclass(frozen=True)
class NetConfig:
    """Shape of a recurrent force network.

    Attributes
    ----------
    lag_d1 : int
        d1 of Eq. 8: how many of the most recent model-rate amplitudes of each channel form the
        node features H[t] (paper: 6).
    hidden_size : int
        LSTM hidden units.
    num_layers : int
        Stacked LSTM layers.
    graph_dim : int
        Columns of W_g in Eq. 8 (features per muscle node after the graph convolution).
    aga_hidden : int
        Width of the two hidden layers of the Angle-Guided-Attention MLP (Eq. 6).
    logit_relu : bool
        Apply the paper's outer ReLU to the adjacency logits before the softmax (Eq. 6-7).
    graph_activation : str
        sigma of Eq. 8, one of :data:`GRAPH_ACTIVATIONS`.
    self_loop_init : float
        Initial logit of the diagonal of the adjacency (0 = uniform attention at start).
    """

    lag_d1: int = 6
    hidden_size: int = 64
    num_layers: int = 1
    graph_dim: int = 8
    aga_hidden: int = 32
    logit_relu: bool = True
    graph_activation: str = "relu"
    self_loop_init: float = 2.0

    def __post_init__(self) -> None:
        for name in ("lag_d1", "hidden_size", "num_layers", "graph_dim", "aga_hidden"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"NetConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.graph_activation not in GRAPH_ACTIVATIONS:
            raise ValueError(
                f"NetConfig.graph_activation must be one of {GRAPH_ACTIVATIONS}, got {self.graph_activation!r}"
            )


@dataclass(frozen=True)
class TrainingConfig:
    """Mini-batch truncated-BPTT training with early stopping (section 2.2(d)).

    Attributes
    ----------
    epochs : int
        Maximum passes over the training windows.
    batch_size : int
        Windows per mini-batch.
    window_s : float
        Length of one training sequence, s (truncated BPTT; state starts at zero per window).
    stride_s : float
        Step between window starts, s.
    learning_rate : float
        Adam step size.
    weight_decay : float
        Adam L2 weight decay.
    val_fraction : float
        Chronological tail of each training recording held out for early stopping, in [0, 0.5).
    patience_epochs : int
        Stop after this many epochs without a validation improvement.
    smooth_lambda : float
        lambda of Eq. 10 (weight of the adjacency smoothness term); paper: 1e-4.
    grad_clip : float
        Global gradient-norm clip (0 disables).
    max_train_s : float or None
        Wall-clock budget for training, s (None = no budget). A budget makes the result depend on
        machine speed; the epoch count alone keeps training deterministic.
    seed : int
        Seeds weight initialisation and window shuffling (no global RNG is touched).
    """

    epochs: int = 60
    batch_size: int = 64
    window_s: float = 2.0
    stride_s: float = 1.0
    learning_rate: float = 3e-3
    weight_decay: float = 0.0
    val_fraction: float = 0.15
    patience_epochs: int = 8
    smooth_lambda: float = 1e-4
    grad_clip: float = 1.0
    max_train_s: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "patience_epochs"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"TrainingConfig.{name} must be >= 1, got {getattr(self, name)}")
        for name in ("window_s", "stride_s", "learning_rate"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"TrainingConfig.{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.val_fraction < 0.5:
            raise ValueError(f"TrainingConfig.val_fraction must be in [0, 0.5), got {self.val_fraction}")
        if self.smooth_lambda < 0:
            raise ValueError(f"TrainingConfig.smooth_lambda must be >= 0, got {self.smooth_lambda}")
        if self.weight_decay < 0:
            raise ValueError(f"TrainingConfig.weight_decay must be >= 0, got {self.weight_decay}")
        if self.grad_clip < 0:
            raise ValueError(f"TrainingConfig.grad_clip must be >= 0, got {self.grad_clip}")
        if self.max_train_s is not None and not self.max_train_s > 0:
            raise ValueError(f"TrainingConfig.max_train_s must be > 0 or None, got {self.max_train_s}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class FOSConfig:
    """Fast orthogonal search (Korenberg) candidate set and stopping rule.

    Attributes
    ----------
    lags : tuple of int
        Model-rate lags (steps) of each EMG feature and angle used as base terms (0 = current).
    products : bool
        Add all pairwise products (and squares) of the base terms, EMG x angle cross terms included.
    max_terms : int
        Largest number of selected terms, the constant included.
    min_rel_reduction : float
        Stop when the best candidate would reduce the residual mean square by less than this
        fraction of the output variance.
    min_rel_energy : float
        A candidate whose part orthogonal to the selected terms has less than this fraction of
        its own mean square is treated as collinear and never selected.
    """

    lags: tuple[int, ...] = (0, 3, 6)
    products: bool = True
    max_terms: int = 40
    min_rel_reduction: float = 1e-4
    min_rel_energy: float = 1e-9

    def __post_init__(self) -> None:
        if not self.lags or any(int(lag) < 0 for lag in self.lags) or len(set(self.lags)) != len(self.lags):
            raise ValueError(f"FOSConfig.lags must be distinct non-negative integers, got {self.lags}")
        if self.max_terms < 1:
            raise ValueError(f"FOSConfig.max_terms must be >= 1, got {self.max_terms}")
        if not 0 <= self.min_rel_reduction < 1:
            raise ValueError(f"FOSConfig.min_rel_reduction must be in [0, 1), got {self.min_rel_reduction}")
        if not 0 < self.min_rel_energy < 1:
            raise ValueError(f"FOSConfig.min_rel_energy must be in (0, 1), got {self.min_rel_energy}")
