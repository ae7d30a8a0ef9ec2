"""EMG -> amplitude features (paper Sec. 2.1.2, Eq. 1-2): batch and streaming forms of the same math.

See :mod:`myocollab.signals.features` and :mod:`myocollab.signals.normalize`.
"""

from myocollab.signals.features import (
    Denoiser,
    StreamingDecimator,
    StreamingFeatures,
    decimate,
    extract_decimated,
    extract_features,
    lowpass,
    moving_rms,
)
from myocollab.signals.normalize import Normaliser

__all__ = [
    "Denoiser",
    "Normaliser",
    "StreamingDecimator",
    "StreamingFeatures",
    "decimate",
    "extract_decimated",
    "extract_features",
    "lowpass",
    "moving_rms",
]
