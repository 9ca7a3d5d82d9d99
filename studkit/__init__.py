"""studkit: robot ultrasonic recordings in, a versioned Spatio-Temporal Ultrasonic Dataset out.

The data flows recordings -> samples -> instances -> shards -> views:
`studkit convert` (:func:`convert`), `studkit validate` (:func:`validate_dataset`) and
:func:`load` for 1-D / 2-D / 3-D arrays.
"""

from studkit._version import __version__
from studkit.convert import ConvertOptions, convert
from studkit.loader import StudDataset, load
from studkit.profiles import Profile, load_profile

__all__ = [
    "ConvertOptions",
    "Profile",
    "StudDataset",
    "__version__",
    "convert",
    "load",
    "load_profile",
]
