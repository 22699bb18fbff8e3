"""The seven rows of the paper's tables (Tables 1-9), in one place.

Each row is a key, the paper's labels (algorithm, variant) and the keywords
of :class:`~rowlib.guidance.Guidance` that build it (section 2.3: the
multiple-band histograms of 2.3.1, the single histogram of 2.3.2, the pattern
method of 2.3.3-2.3.4 on all or 20/10 image lines). The sweeps, the check,
the timing and the notebooks read this table and nothing else.
"""

from __future__ import annotations

import dataclasses

from ..camera import Camera
from ..crop import Crop
from ..multiband import MultiBandHistogram
from ..pattern import PatternMatcher, VolumeFollower
from ..single_histogram import SingleHistogram

__all__ = ["TABLE", "VARIANTS", "ORDER", "GUIDANCE", "KEYS", "Variant", "make_algorithm"]

#: key, the paper's (algorithm, variant), and the Guidance keywords of each row, in the paper's order.
TABLE = (
    ("hists_with_dist", "Hists", "With Dist.", dict(method="multiband", undistort=False)),
    ("hists_no_dist", "Hists", "No Dist.", dict(method="multiband", undistort=True)),
    ("hist_with_dist", "Hist", "With Dist.", dict(method="single", undistort=False)),
    ("hist_no_dist", "Hist", "No Dist.", dict(method="single", undistort=True)),
    ("pattern_all", "Pattern", "All Lines", dict(method="pattern", lines=None)),
    ("pattern_20", "Pattern", "20 Lines", dict(method="pattern", lines=20)),
    ("pattern_10", "Pattern", "10 Lines", dict(method="pattern", lines=10)),
)

#: The rows as (algorithm, variant) label pairs, in the paper's order.
ORDER = [(algorithm, variant) for _, algorithm, variant, _ in TABLE]
#: (algorithm, variant) -> Guidance keywords.
GUIDANCE = {(algorithm, variant): kwargs for _, algorithm, variant, kwargs in TABLE}
#: (algorithm, variant) -> key.
KEYS = {(algorithm, variant): key for key, algorithm, variant, _ in TABLE}

_CLASSES = {"multiband": MultiBandHistogram, "single": SingleHistogram, "pattern": PatternMatcher}


@dataclasses.dataclass(frozen=True)
class Variant:
    """One row of the paper's tables: an algorithm, its variant, and options.

    ``options`` are extra keyword arguments of the algorithm, as a sorted
    tuple of (name, value) pairs, for the side studies (median filter on or
    off...); ``plant_height_factor`` and ``plant_width_factor`` scale the
    pattern templates' plant volume from the crop's (a wrong guess of the plants).
    """

    algorithm: str
    variant: str
    options: tuple = ()

    @property
    def options_label(self) -> str:
        return ",".join(f"{k}={v}" for k, v in self.options)

    def with_options(self, **options) -> "Variant":
        merged = dict(self.options) | options
        return dataclasses.replace(self, options=tuple(sorted(merged.items())))

    @property
    def key(self) -> str:
        """The row's key in :data:`TABLE` (``"pattern_20"`` ...)."""
        return KEYS[(self.algorithm, self.variant)]


#: The seven rows as :class:`Variant` objects (no options), in the paper's order.
VARIANTS = tuple(Variant(algorithm, variant) for algorithm, variant in ORDER)


def make_algorithm(variant: Variant, camera: Camera, crop: Crop):
    """The algorithm object of a table row (section 2.3), from what a farmer knows.

    A method is built from the camera, the crop's nominal numbers and its own
    options: nothing of the twin reaches it (no rendered frame, mask or
    measured width, and none of its settings: how the twin draws its plants
    does not shape the templates). Every window and range comes from the
    camera geometry. The pattern templates take the crop's plant volume
    (height and width, section 2.3.3: "the volume occupied around the sowing
    line ... using a perspective representation"), scaled by the variant's
    ``plant_height_factor`` and ``plant_width_factor`` when it has them.
    With ``plant_size="auto"`` it is a :class:`~rowlib.pattern.VolumeFollower`
    of the matcher, as :class:`~rowlib.guidance.Guidance` measures: its
    ``reset()`` starts a new sequence of frames.
    """
    opts = dict(variant.options)
    row = (variant.algorithm, variant.variant)
    if row not in GUIDANCE:
        known = sorted({a for a, _ in ORDER})
        if variant.algorithm not in known:
            raise ValueError(f"unknown algorithm {variant.algorithm!r}")
        raise ValueError(f"unknown {'histogram' if variant.algorithm != 'Pattern' else 'pattern'} variant "
                         f"{variant.variant!r}")
    kwargs = dict(GUIDANCE[row])
    method = kwargs.pop("method")
    if method == "pattern":
        # a wrong guess of the plants: template volume scaled from the crop's
        sizes = dict(height=crop.plant_height_m, width=crop.plant_width_m)
        for name in ("height", "width"):
            factor = opts.pop(f"plant_{name}_factor", None)
            if factor is not None:
                opts[f"plant_{name}_m"] = sizes[name] * float(factor)
    algorithm = _CLASSES[method](camera, crop, **kwargs, **opts)
    if method == "pattern" and algorithm.plant_size == "auto":
        # the volume followed over a task's frames, as Guidance follows it (run_task resets it per task)
        return VolumeFollower(algorithm)
    return algorithm
