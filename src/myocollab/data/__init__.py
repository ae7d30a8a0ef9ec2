"""myocollab.data: recordings, their readers/writers, validation, alignment and splits.

The main entry points::

    from myocollab.data import Recording, read_recording, write_recording, read_any, ColumnMap
    from myocollab.data.demos import Demonstration, read_demos, write_demos
    from myocollab.data.splits import chronological_split
    from myocollab.data.align import align_to_clock
    from myocollab.data.validate import RecordingError, ValidationConfig, validate_recording
"""

from myocollab.data.columns import ColumnMap
from myocollab.data.io import read_any, read_recording, write_recording
from myocollab.data.recording import Recording
from myocollab.data.validate import RecordingError, ValidationConfig, validate_recording

__all__ = [
    "ColumnMap",
    "Recording",
    "RecordingError",
    "ValidationConfig",
    "read_any",
    "read_recording",
    "validate_recording",
    "write_recording",
]
