"""What a controller calls per frame: segmentation plus one algorithm (paper Fig. 8, section 3.4).

``Guidance(camera, crop).measure(rgb)`` runs the Lab segmentation of section
2.1 and then the chosen measurement of section 2.3, and returns a
:class:`~rowlib.measurement.Measurement`. The controller should reject a
measurement whose confidence is below its threshold (section 3.3).

By default the work runs on the fast path of section 3.4 (:mod:`rowlib._fast`:
a segmentation table over every RGB colour, only the analysed lines of the
pattern method segmented, bit-packed XNOR), which gives for a given tint
*exactly* the measurement of the straightforward implementation,
``engine="reference"`` (segment the whole frame in Lab, then the algorithm).
"""

from __future__ import annotations

import numpy as np

from . import _kernels
from ._fast import FastPath
from ._tint import TintFollower
from ._validate import check_bool, check_choice, check_rgb
from .camera import Camera
from .crop import Crop
from .measurement import NO_PATTERN, Measurement
from .multiband import MultiBandHistogram
from .pattern import PatternMatcher, VolumeFollower
from .segmentation import DEFAULT_RADIUS_AB, segment_lab, target_tint
from .single_histogram import SingleHistogram

__all__ = ["Guidance", "METHODS", "ENGINES", "resolve_engine"]

#: Method names accepted by :class:`Guidance`.
METHODS = ("pattern", "single", "multiband")
#: Engine names accepted by :class:`Guidance`.
ENGINES = ("auto", "numba", "numpy", "reference")


class _DefaultLines(int):
    """The pattern method's default of 20 lines, told apart from a ``lines`` the caller gave."""

    def __repr__(self):
        return "20"


#: ``Guidance``'s default ``lines``: 20 for the pattern method; the histogram methods take no ``lines``.
_DEFAULT_LINES = _DefaultLines(20)


def resolve_engine(engine: str) -> str:
    """The engine :class:`Guidance` runs for ``engine``: ``"auto"`` is numba where it is installed, else numpy.

    Raises
    ------
    ValueError
        On an unknown name, or ``"numba"`` where numba is not installed.

    Examples
    --------
    >>> resolve_engine("reference")
    'reference'
    """
    check_choice(engine, "engine", ENGINES)
    if engine == "auto":
        return "numba" if _kernels.HAVE_NUMBA else "numpy"
    if engine == "numba" and not _kernels.HAVE_NUMBA:
        raise ValueError("engine='numba' needs numba, which is not installed here; use engine='auto' or 'numpy'")
    return engine


class Guidance:
    """Per-frame row offset: segmentation then measurement (Fig. 8), fast by default (section 3.4).

    Parameters
    ----------
    camera : Camera
    crop : Crop
    method : {"pattern", "single", "multiband"}
        XNOR template matching (2.3.3), the single histogram after perspective
        correction (2.3.2) or the multiple-band histograms (2.3.1).
    lines : int or None
        Analysed image rows of the pattern method (None = all rows; default
        20). The histogram methods read every row and take no other ``lines``.
    undistort : bool
        Correct the lens distortion first (histogram methods only; the pattern
        method's templates already contain it).
    target_ab : (float, float), optional
        Target tint (a*, b*) of the crop, CIE units. When omitted the tint is
        automatic (see Notes).
    radius_ab : (float, float)
        Radii of the Lab ellipse, CIE units.
    engine : {"auto", "numba", "numpy", "reference"}
        ``"reference"`` is the straightforward implementation: the Lab
        segmentation of the whole frame by
        :func:`~rowlib.segmentation.segment_lab`, then the algorithm. The
        others are the fast path (:mod:`rowlib._fast`), with its per-frame
        work compiled by numba (``"numba"``) or in numpy and OpenCV calls
        (``"numpy"``); ``"auto"`` is numba where it is installed, else numpy.
        For a given tint every engine gives the same measurement, bit for bit.
    **options
        Passed to the algorithm (e.g. ``median``, ``dilate``, ``bands``;
        ``plant_size="auto"`` for templates that follow the plants' size:
        :meth:`measure` then follows the volume over the frames with a
        :class:`~rowlib.pattern.VolumeFollower`, and :meth:`reset` forgets it).

    Attributes
    ----------
    engine : str
        The engine in use (``"auto"`` resolved).
    algorithm : PatternMatcher, SingleHistogram or MultiBandHistogram
        The measurement of section 2.3 (shared with :attr:`reference`).
    reference : Guidance
        The straightforward implementation with the same parameters
        (``self`` when ``engine="reference"``).
    options : dict
        ``lines`` or ``undistort`` and the algorithm's ``**options``, as given:
        ``Guidance(camera, crop, method=g.method, **g.options)`` is the same
        configuration.
    tint_ab : (float, float) or None
        The tint the last frame was segmented with: ``target_ab`` when it is
        given, else the automatic tint of that frame (None before the first
        frame, or while no frame had vegetation). ``Guidance(camera, crop,
        target_ab=g.tint_ab, engine="reference")`` gives the measurement ``g``
        gave, bit for bit.

    Notes
    -----
    *Automatic tint* (``target_ab`` omitted). The reference engine takes the
    tint of every frame anew, :func:`~rowlib.segmentation.target_tint` of the
    whole frame (the mean (a*, b*) of what excess green with Otsu's threshold
    calls vegetation), as section 2.1 describes; that costs milliseconds.
    The fast engines follow the tint instead (:mod:`rowlib._tint`):

    - every 4th frame (every frame until there is a tint), the same rule on
      a grid of about 1000 pixels over the whole frame (Otsu's threshold of
      chromatic green in 256 levels, the mean (a*, b*) above it), within 1
      CIE unit of ``target_tint`` on the tests' twin frames (the reference's
      own tint moves by 3-5 units from one twin frame to the next);
    - an exponential mean of those estimates, weight 1/8 for the new one
      (half-life 5.2 estimates, 21 frames or 0.7 s at 30 frames per second;
      90 % of a step change of light after 17 estimates); the *first frame*
      is segmented with its own estimate;
    - the tint in use snaps to a grid of 1/16 of each ellipse radius and
      moves only when the mean is more than one step away, so the ellipse is
      never off the mean by more than 1/16 of its size and the exact
      segmentation table (:mod:`rowlib._colour_table`, about 10 ms to build
      with numba, 0.1 s with numpy) is rebuilt only then; the last 16 (numba)
      or 4 (numpy) tables are kept.

    It is deterministic: the same frames in the same order give the same
    tints and measurements (:meth:`reset` starts a new sequence). A frame
    whose grid has no vegetation keeps the tint; before any tint the
    measurement is :data:`~rowlib.measurement.NO_PATTERN`, as the reference
    gives for a frame without vegetation. :meth:`measure`, :meth:`segment`,
    :meth:`analysed` and :meth:`scores` each count as one frame.

    The fast engines allocate their per-frame buffers once, in the object: use
    one object per thread. Building one costs the algorithm's construction,
    once per process the Lab cell of every colour (under a second, 32 MB;
    with numba also the colours grouped by cell, 0.3 s and 64 MB more),
    and the table of a given ``target_ab``; with numba the kernels are
    compiled (or loaded from numba's cache) then, not on the first frame.

    Examples
    --------
    >>> import numpy as np
    >>> g = Guidance(Camera.paper(), Crop.maize(), target_ab=(-40.0, 40.0))
    >>> g.engine in ("numba", "numpy")
    True
    >>> g.measure(np.zeros((240, 320, 3), np.uint8))   # no plant: no pattern
    Measurement(offset_m=0.0, confidence=0.0)
    """

    def __init__(self, camera: Camera, crop: Crop, *, method: str = "pattern", lines=_DEFAULT_LINES,
                 undistort: bool = False, target_ab=None, radius_ab=DEFAULT_RADIUS_AB, engine: str = "auto",
                 **options):
        if not isinstance(camera, Camera):
            raise TypeError(f"camera must be a rowlib.Camera, got {type(camera).__name__}")
        if not isinstance(crop, Crop):
            raise TypeError(f"crop must be a rowlib.Crop, got {type(crop).__name__}")
        self.engine = resolve_engine(engine)
        check_choice(method, "method", METHODS)
        undistort = check_bool(undistort, "undistort")
        if method != "pattern" and not (lines is _DEFAULT_LINES or lines is None):
            raise ValueError(f"lines is for the pattern method: method={method!r} reads every image row, "
                             f"got lines={lines!r}")
        lines = int(lines) if lines is _DEFAULT_LINES else lines
        if method == "pattern" and undistort:
            raise ValueError("undistort=True is for the histogram methods; the pattern method's "
                             "templates already include the lens distortion")
        self.camera, self.crop, self.method = camera, crop, method
        self._shape3 = tuple(camera.size) + (3,)
        self.target_ab, self.radius_ab = target_ab, radius_ab
        self.options = (dict(lines=lines) if method == "pattern" else dict(undistort=undistort)) | options
        # validate the segmentation parameters now, not on the first frame
        segment_lab(np.zeros((1, 1, 3), np.uint8), target_ab=(0.0, 0.0) if target_ab is None else target_ab,
                    radius_ab=radius_ab)
        self.tint_ab = None if target_ab is None else tuple(float(v) for v in target_ab)
        if self.engine != "reference":
            self.reference = Guidance(camera, crop, method=method, target_ab=target_ab, radius_ab=radius_ab,
                                      engine="reference", **self.options)
            self.algorithm = self.reference.algorithm
            numba = self.engine == "numba"
            self._fast = FastPath(self.algorithm, method, radius_ab=radius_ab, numba=numba)
            self._volume = self._volume_follower()     # its own state: the reference has another
            if target_ab is None:
                self._follower = TintFollower(camera.size, radius_ab, numba=numba)
            else:
                self._follower = None
                self._fast.set_tint(self.tint_ab)
            return
        self.reference, self._fast, self._follower, self._volume = self, None, None, None
        if method == "pattern":
            self.algorithm = PatternMatcher(camera, crop, lines=lines, **options)
            self._volume = self._volume_follower()
        elif method == "single":
            self.algorithm = SingleHistogram(camera, crop, undistort=undistort, **options)
        else:
            self.algorithm = MultiBandHistogram(camera, crop, undistort=undistort, **options)

    def reset(self):
        """Forget the frames seen: the automatic tint (and the plant volume of ``plant_size="auto"``)
        start anew on the next frame."""
        if self._volume is not None:
            self._volume.reset()
        if self._follower is not None:
            self._follower.reset()
            self.tint_ab = None
        elif self.target_ab is None:
            self.tint_ab = None

    # ------------------------------------------------------------------ per frame
    def segment(self, rgb) -> np.ndarray:
        """The plant mask of one RGB frame (section 2.1), with the tint of :attr:`tint_ab`.

        Raises
        ------
        ValueError
            With the automatic tint, on a frame without vegetation before any tint.
        """
        self._check(rgb)
        if self._tint(rgb) is None:
            raise ValueError("segment: no tint yet (no vegetation found in the frames so far); pass target_ab")
        if self._fast is None:
            return segment_lab(rgb, target_ab=self.tint_ab, radius_ab=self.radius_ab)
        return self._fast.segment(rgb)

    def measure(self, rgb) -> Measurement:
        """Offset and confidence of one ``(H, W, 3)`` uint8 RGB frame.

        :data:`~rowlib.measurement.NO_PATTERN` on a frame whose mask holds no
        plant (or only plant), and with the automatic tint before any tint.
        """
        # the checks of _check in three comparisons for the frames a controller sends (an ndarray of the
        # camera's shape, uint8); anything else gets the full check and its message
        if rgb.__class__ is not np.ndarray or rgb.shape != self._shape3 or rgb.dtype != np.uint8:
            self._check(rgb)
        if self._tint(rgb) is None:
            return NO_PATTERN
        if self._fast is None:
            mask = segment_lab(rgb, target_ab=self.tint_ab, radius_ab=self.radius_ab)
            return self.algorithm.measure(mask) if self._volume is None else self._volume.measure(mask)
        return self._fast.measure(rgb) if self._volume is None else self._fast.measure_with(rgb, self._volume)

    def analysed(self, rgb) -> np.ndarray:
        """The analysed rows of the pattern method: ``algorithm.analysed(segment(rgb))``.

        Returns
        -------
        rows : (n_rows, W) bool ndarray
        """
        self._check_pattern()
        if self._fast is None:
            return self.algorithm.analysed(self.segment(rgb))
        self._tinted(rgb, "analysed")
        return self._fast.analysed(rgb)

    def scores(self, rgb) -> np.ndarray:
        """XNOR scores of every template (pattern method): ``algorithm.scores_reference(segment(rgb))``.

        Returns
        -------
        scores : (n_templates,) int64 ndarray (one per offset, bank after bank with plant_size="auto")
        """
        self._check_pattern()
        if self._fast is None:
            return self.algorithm.scores_reference(self.segment(rgb))
        self._tinted(rgb, "scores")
        return self._fast.scores(rgb)

    # ------------------------------------------------------------------ internals
    def _volume_follower(self):
        """The plant volume followed over the frames, for the pattern method with ``plant_size="auto"``."""
        if self.method == "pattern" and self.algorithm.plant_size == "auto":
            return VolumeFollower(self.algorithm)
        return None

    def _tinted(self, rgb, caller: str):
        """Check ``rgb`` and follow the tint on it; raise if no tint is known yet (for ``caller``)."""
        self._check(rgb)
        if self._tint(rgb) is None:
            raise ValueError(f"{caller}: no tint yet (no vegetation found in the frames so far); pass target_ab")

    def _check(self, rgb):
        check_rgb(rgb)
        if rgb.shape[:2] != self.camera.size:
            raise ValueError(f"rgb must have the camera's size {self.camera.size}, got shape {rgb.shape}")

    def _check_pattern(self):
        if self.method != "pattern":
            raise ValueError(f"analysed() and scores() are for the pattern method, got method={self.method!r}")

    def _tint(self, rgb):
        """The tint of this frame (recorded in :attr:`tint_ab`), or None."""
        if self.target_ab is not None:
            return self.tint_ab
        if self._follower is None:          # reference: the whole frame's tint, every frame
            try:
                self.tint_ab = target_tint(rgb)
            except ValueError:              # no vegetation at all to take a tint from
                self.tint_ab = None
            return self.tint_ab
        self.tint_ab = self._follower.update(rgb)
        if self.tint_ab is not None:
            self._fast.set_tint(self.tint_ab)
        return self.tint_ab
