"""The front camera: pinhole geometry, lens distortion and the bird's-eye view.

Implements the camera model that sections 2.2 and 2.3.3 of the paper rely on:
a camera at ``height_m`` above flat ground, its optical axis ``tilt_deg`` below
the horizontal, focal lengths from the field of view, and radial (barrel) lens
distortion in OpenCV's model. Every projection goes through OpenCV
(``projectPoints``, ``undistortPoints``, ``initUndistortRectifyMap``, ``remap``,
``getPerspectiveTransform``), so a user with a calibrated camera can pass the
``K`` and ``dist`` of ``cv2.calibrateCamera`` straight to
:meth:`Camera.from_opencv`.

Frames: ground X to the right, Y forward along the rows, Z up, origin on the
ground below the camera. Image u to the right, v down, pixel centres at integer
coordinates, principal point at the image centre ``((W-1)/2, (H-1)/2)``.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cached_property

import cv2
import numpy as np

from ._validate import check_finite, check_positive, check_size
from .crop import Crop

__all__ = ["Camera", "PAPER_DIST", "FOV_RANGE_DEG"]

#: Barrel distortion of :meth:`Camera.paper` (k1, k2, p1, p2, k3), OpenCV order.
#: A C-mount 6 mm lens that covers 45 x 60 degrees is a wide lens for its
#: (1/2"-class) sensor, and the low-cost CCTV lenses of this kind show a
#: distortion of the order of 10 % at the corners. With k1 = -0.25, k2 = 0.05
#: the image corner (normalised radius^2 = 0.505) moves 11.4 % towards the
#: centre and the middle of the left and right edges 7.8 %; the centre of the
#: image is nearly untouched. This is strong enough that the rows bend visibly
#: at the borders, which is what the paper's comparison with and without
#: correction is about (section 2.2); a user passes their own calibration with
#: :meth:`Camera.from_opencv`.
PAPER_DIST = (-0.25, 0.05, 0.0, 0.0, 0.0)

#: Field of view a camera may have on either axis, degrees: below 5 a "camera"
#: is a telescope, above 170 no pinhole model with a polynomial lens holds.
FOV_RANGE_DEG = (5.0, 170.0)

#: Lengths of the distortion vectors OpenCV defines (calib3d: k1 k2 p1 p2 [k3 [k4 k5 k6 [s1-s4 [tx ty]]]]).
_OPENCV_DIST_SIZES = (4, 5, 8, 12, 14)

#: The image types :meth:`Camera.undistort` and :meth:`Camera.distort` remap (``cv2.remap``'s, and bool masks).
_REMAP_DTYPES = tuple(np.dtype(t) for t in (np.bool_, np.uint8, np.uint16, np.int16, np.float32, np.float64))
#: ... and the most channels OpenCV's Python binding wraps for them.
_REMAP_MAX_CHANNELS = 128

# OpenCV's undistortPoints runs 5 iterations by default, which leaves errors of
# several hundredths of a pixel in the corners of a strongly distorted lens.
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)


@dataclasses.dataclass(frozen=True)
class Camera:
    """A pinhole camera with lens distortion above flat ground.

    Parameters
    ----------
    height_m : float
        Height of the optical centre above the ground, > 0.
    tilt_deg : float
        Angle of the optical axis below the horizontal, in (0, 90).
    fov_deg : (float, float)
        Field of view (vertical, horizontal) in degrees, each in [5, 170]
        (:data:`FOV_RANGE_DEG`).
        Focal lengths are ``fx = (W/2) / tan(fov_h/2)``, ``fy = (H/2) / tan(fov_v/2)``.
    size : (int, int)
        Image size (H, W) in pixels.
    dist : (float, float, float, float, float)
        Lens distortion (k1, k2, p1, p2, k3) in OpenCV's model and order. Its
        radial part ``r_d = r (1 + k1 r^2 + k2 r^4 + k3 r^6)`` (normalised
        radii) must increase from the image centre until it reaches the
        farthest image corner: a lens whose map turns back folds the image
        onto itself, and no ray can be found for the pixels beyond the fold.
    intrinsics : (float, float, float, float), optional
        (fx, fy, cx, cy) in pixels, overriding the values derived from
        ``fov_deg``; set by :meth:`from_opencv`.

    Raises
    ------
    ValueError
        For a tilt outside (0, 90), non-positive height or size, a field of
        view outside [5, 170] degrees, a malformed ``dist``, a lens distortion
        that folds the image back, or non-finite numbers.

    Examples
    --------
    >>> cam = Camera.paper()
    >>> cam.size, round(cam.fx, 2), round(cam.fy, 2)
    ((240, 320), 277.13, 289.71)
    """

    height_m: float
    tilt_deg: float
    fov_deg: tuple[float, float] = (45.0, 60.0)
    size: tuple[int, int] = (240, 320)
    dist: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    intrinsics: tuple[float, float, float, float] | None = None

    def __post_init__(self):
        set_ = object.__setattr__  # frozen: normalise the fields once, here
        set_(self, "height_m", check_positive(self.height_m, "height_m"))
        tilt = check_finite(self.tilt_deg, "tilt_deg")
        if not 0.0 < tilt < 90.0:
            raise ValueError(f"tilt_deg must be in (0, 90), got tilt_deg={tilt!r}")
        set_(self, "tilt_deg", tilt)
        try:
            fov_v, fov_h = self.fov_deg
        except (TypeError, ValueError):
            raise ValueError(
                f"fov_deg must be a pair (vertical, horizontal), got fov_deg={self.fov_deg!r}"
            ) from None
        fov = []
        for value, label in ((fov_v, "fov_deg[0] (vertical)"), (fov_h, "fov_deg[1] (horizontal)")):
            value = check_finite(value, label)
            lo, hi = FOV_RANGE_DEG
            if not lo <= value <= hi:
                raise ValueError(f"{label} must be in [{lo:g}, {hi:g}] degrees, got {value!r}")
            fov.append(value)
        set_(self, "fov_deg", tuple(fov))
        set_(self, "size", check_size(self.size, "size"))
        try:
            dist = tuple(check_finite(d, f"dist[{i}]") for i, d in enumerate(self.dist))
        except TypeError:
            raise ValueError(f"dist must be 5 numbers (k1, k2, p1, p2, k3), got dist={self.dist!r}") from None
        if len(dist) != 5:
            raise ValueError(f"dist must be 5 numbers (k1, k2, p1, p2, k3), got dist={self.dist!r}")
        set_(self, "dist", dist)
        if self.intrinsics is not None:
            try:
                fx, fy, cx, cy = (check_finite(v, "intrinsics") for v in self.intrinsics)
            except (TypeError, ValueError) as exc:
                raise ValueError(
                    f"intrinsics must be 4 finite numbers (fx, fy, cx, cy), got intrinsics={self.intrinsics!r}"
                ) from exc
            if fx <= 0 or fy <= 0:
                raise ValueError(f"focal lengths must be > 0, got intrinsics={self.intrinsics!r}")
            h, w = self.size
            if not (-0.5 <= cx <= w - 0.5 and -0.5 <= cy <= h - 0.5):    # pixel centres at 0 .. W - 1
                raise ValueError(f"the principal point (cx, cy) = ({cx:g}, {cy:g}) must lie in the {w}x{h} image "
                                 f"(size=(H, W)={self.size}): intrinsics=({fx:g}, {fy:g}, {cx:g}, {cy:g})")
            set_(self, "intrinsics", (fx, fy, cx, cy))
            # calibrated focal lengths: the field of view they give must be possible too
            for f, n, label in ((fy, self.size[0], "vertical"), (fx, self.size[1], "horizontal")):
                fov = math.degrees(2 * math.atan(n / 2 / f))
                if not FOV_RANGE_DEG[0] <= fov <= FOV_RANGE_DEG[1]:
                    raise ValueError(f"intrinsics give a {label} field of view of {fov:.3g} degrees, outside "
                                     f"[{FOV_RANGE_DEG[0]:g}, {FOV_RANGE_DEG[1]:g}]: intrinsics={self.intrinsics!r}")
        self._check_no_fold()
        self._check_ground_in_view()

    def _check_ground_in_view(self):
        """Raise unless the bottom row of the image sees the ground (below the horizon)."""
        h, w = self.size
        ray = self.pixel_rays((w - 1) / 2, h - 1)
        if not np.isfinite(ray).all():
            raise ValueError(f"the lens distortion dist={self.dist!r} gives the bottom of the image no ray "
                             f"(its model does not invert there): check dist")
        if not ray[2] < 0:
            above = math.degrees(math.asin(min(1.0, max(-1.0, float(ray[2])))))
            raise ValueError(
                f"the ground is not in view: the bottom of the image looks {above:.3g} degrees above the "
                f"horizon (tilt_deg={self.tilt_deg!r}, intrinsics={self.intrinsics!r}); check the principal "
                f"point and focal lengths")

    def _check_no_fold(self):
        """Raise unless the radial distortion increases out to the farthest image corner."""
        k1, k2, _, _, k3 = self.dist
        if k1 == k2 == k3 == 0.0:
            return
        h, w = self.size
        # normalised (distorted) radius of the farthest corner pixel of the captured image
        du = max(abs(0 - self.cx), abs(w - 1 - self.cx)) / self.fx
        dv = max(abs(0 - self.cy), abs(h - 1 - self.cy)) / self.fy
        rd_corner = math.hypot(du, dv)
        # d r_d / d r = 1 + 3 k1 s + 5 k2 s^2 + 7 k3 s^3 with s = r^2: its first positive root
        roots = np.roots([7 * k3, 5 * k2, 3 * k1, 1.0])
        s = roots.real[(np.abs(roots.imag) < 1e-12) & (roots.real > 0)]
        if s.size == 0:
            return  # r_d increases for every radius
        s0 = float(s.min())
        rd_max = math.sqrt(s0) * (1 + k1 * s0 + k2 * s0**2 + k3 * s0**3)
        if rd_max <= rd_corner:
            raise ValueError(
                f"dist=(k1={k1:g}, k2={k2:g}, k3={k3:g}) folds the image back: the radial distortion "
                f"r_d = r (1 + k1 r^2 + k2 r^4 + k3 r^6) stops increasing at r = {math.sqrt(s0):.3f} "
                f"(r_d = {rd_max:.3f}), before it reaches the farthest image corner (normalised radius "
                f"{rd_corner:.3f}); check the calibration's coefficients, or that they belong to this "
                f"image size and field of view"
            )

    # ------------------------------------------------------------------ factories
    @classmethod
    def paper(cls, *, distorted: bool = True) -> "Camera":
        """The paper's camera: 1.1 m high, 45 deg tilt, FOV 45 x 60 deg, 240 x 320.

        ``distorted=False`` gives the same optics with an ideal lens. The
        distortion is :data:`PAPER_DIST`; see its comment for the choice.
        """
        return cls(1.1, 45.0, (45.0, 60.0), (240, 320), PAPER_DIST if distorted else (0.0,) * 5)

    @classmethod
    def from_opencv(cls, K, dist, size, height_m, tilt_deg) -> "Camera":
        """A camera from OpenCV calibration results (``cv2.calibrateCamera``).

        Parameters
        ----------
        K : (3, 3) array_like
            Intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels.
        dist : array_like
            Distortion coefficients, 4, 5, 8, 12 or 14 of them (OpenCV's models);
            the first five (k1, k2, p1, p2, k3) are used (four: k3 = 0); further
            (rational, thin-prism, tilt) terms must be 0.
        size : (int, int)
            Image size (H, W).
        height_m, tilt_deg : float
            Mounting of the camera, as in :class:`Camera`.
        """
        if dist is None:
            raise ValueError("dist is None: give OpenCV's distortion coefficients (k1, k2, p1, p2[, k3, ...]), "
                             "or (0, 0, 0, 0, 0) for an ideal lens")
        try:
            K = np.asarray(K, dtype=float)
            d = np.asarray(dist, dtype=float).ravel()
        except (TypeError, ValueError):
            raise ValueError(f"K and dist must be arrays of numbers, got K={K!r}, dist={dist!r}") from None
        if K.shape != (3, 3):
            raise ValueError(f"K must be a 3x3 matrix, got shape {K.shape}")
        if not np.isfinite(K).all():
            raise ValueError(f"K must be finite, got K={K.tolist()}")
        # the pinhole of OpenCV's calibrateCamera: no skew, nothing below the diagonal, bottom row [0, 0, 1]
        if K[0, 1] != 0:
            raise ValueError(f"K has a skew K[0, 1]={float(K[0, 1])!r}: rowlib's camera (as cv2.calibrateCamera's) has none")
        if K[1, 0] != 0:
            raise ValueError(f"K[1, 0] must be 0 (an upper-triangular intrinsic matrix), got K[1, 0]={float(K[1, 0])!r}")
        if K[2].tolist() != [0.0, 0.0, 1.0]:
            raise ValueError(f"K's bottom row must be [0, 0, 1], got K[2]={K[2].tolist()}")
        if d.size not in _OPENCV_DIST_SIZES:
            raise ValueError(f"dist must hold 4, 5, 8, 12 or 14 coefficients (OpenCV's models), "
                             f"got {d.size}: dist={d.tolist()}")
        if not np.isfinite(d).all():
            raise ValueError(f"dist must be finite, got dist={d.tolist()}")
        if d.size > 5 and np.any(d[5:] != 0):
            raise ValueError(f"only (k1, k2, p1, p2, k3) are supported, got dist={d.tolist()}")
        d = np.pad(d[:5], (0, max(0, 5 - d.size)))
        h, w = check_size(size, "size")
        fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
        if not (fx > 0 and fy > 0):
            raise ValueError(f"K must have positive focal lengths, got fx={fx}, fy={fy}")
        fov = (math.degrees(2 * math.atan(h / 2 / fy)), math.degrees(2 * math.atan(w / 2 / fx)))
        return cls(height_m, tilt_deg, fov, (h, w), tuple(d), (fx, fy, cx, cy))

    @classmethod
    def from_rows(cls, frames, crop, *, fov_deg=None, dist=None, size=None, foliage_height_m=0.0):
        """The height and tilt of a camera measured from frames of rows on flat ground.

        A thin front to :func:`rowlib.mount.fit_mount` (see there and its
        module for the model): the rows of each frame are found by
        :func:`rowlib.selfcal.fit_rows`, their vanishing point and spacing
        refined by a straight-row fit of the row edges on the lower image,
        and the frames combined by their median, outliers rejected.

        Parameters
        ----------
        frames : sequence of (H, W, 3) uint8 RGB ndarray or (H, W) bool ndarray
            Frames of the camera (or their plant masks).
        crop : Crop
            The crop, for its row spacing.
        fov_deg : (float, float), optional
            Field of view (vertical, horizontal); default the paper's (45, 60).
        dist : (float, float, float, float, float), optional
            Lens distortion, OpenCV's order; default an ideal lens.
        size : (int, int), optional
            Image size (H, W); default the frames'.
        foliage_height_m : float
            Height above the ground of the plants' green that the rows are
            seen by, metres (default 0: on the ground; about half the plant
            height for upright plants seen from the side).

        Returns
        -------
        camera : Camera
        report : rowlib.mount.MountFit
            Per-frame residuals and status, frames used, uncertainty of height and tilt.

        Raises
        ------
        ValueError
            When no frame shows rows, or no frame gives a possible mount; the
            message names each frame and why.
        """
        from .mount import fit_mount  # the fit needs the camera; imported here to keep one import direction

        if not isinstance(crop, Crop):
            raise TypeError(f"crop must be a rowlib.Crop, got {type(crop).__name__}")
        if isinstance(frames, np.ndarray) and (frames.ndim == 2 or (frames.ndim == 3 and frames.shape[-1] == 3)):
            raise ValueError(f"frames must be a sequence of frames (a list of (H, W, 3) arrays), got one array of "
                             f"shape {frames.shape}: pass [frame]")
        fit = fit_mount(frames, crop.row_spacing_m, fov_deg=fov_deg, dist=dist, size=size,
                        foliage_height_m=foliage_height_m)
        return fit.camera, fit

    def resized(self, size) -> "Camera":
        """The same optics (field of view, distortion, mounting) at another image size.

        Calibrated intrinsics are scaled with the image.
        """
        h, w = check_size(size, "size")
        intr = None
        if self.intrinsics is not None:
            fx, fy, cx, cy = self.intrinsics
            sx, sy = w / self.width, h / self.height
            intr = (fx * sx, fy * sy, (cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5)
        return dataclasses.replace(self, size=(h, w), intrinsics=intr)

    def without_distortion(self) -> "Camera":
        """The same camera with an ideal lens."""
        return dataclasses.replace(self, dist=(0.0,) * 5)

    def with_distortion(self, dist) -> "Camera":
        """The same camera with the lens distortion ``dist`` (k1, k2, p1, p2, k3), OpenCV order."""
        return dataclasses.replace(self, dist=dist)

    # ------------------------------------------------------------------ intrinsics
    @property
    def height(self) -> int:
        """Image height H in pixels."""
        return self.size[0]

    @property
    def width(self) -> int:
        """Image width W in pixels."""
        return self.size[1]

    @property
    def fx(self) -> float:
        """Horizontal focal length in pixels."""
        if self.intrinsics is not None:
            return self.intrinsics[0]
        return (self.width / 2) / math.tan(math.radians(self.fov_deg[1]) / 2)

    @property
    def fy(self) -> float:
        """Vertical focal length in pixels."""
        if self.intrinsics is not None:
            return self.intrinsics[1]
        return (self.height / 2) / math.tan(math.radians(self.fov_deg[0]) / 2)

    @property
    def cx(self) -> float:
        """Principal point u in pixels."""
        return self.intrinsics[2] if self.intrinsics is not None else (self.width - 1) / 2

    @property
    def cy(self) -> float:
        """Principal point v in pixels."""
        return self.intrinsics[3] if self.intrinsics is not None else (self.height - 1) / 2

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix (a new array on every call)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_coeffs(self) -> np.ndarray:
        """Distortion coefficients as the (5,) float64 array OpenCV expects."""
        return np.array(self.dist, dtype=float)

    @property
    def has_distortion(self) -> bool:
        """True when any distortion coefficient is non-zero."""
        return any(d != 0.0 for d in self.dist)

    # ------------------------------------------------------------------ extrinsics
    @cached_property
    def R(self) -> np.ndarray:
        """Rotation ground -> camera (rows: camera x, y, z axes in ground frame)."""
        t = math.radians(self.tilt_deg)
        s, c = math.sin(t), math.cos(t)
        # camera x = ground X; camera z (optical axis) = (0, cos t, -sin t);
        # camera y = z cross x = (0, -sin t, -cos t), pointing down in the image.
        return np.array([[1.0, 0.0, 0.0], [0.0, -s, -c], [0.0, c, -s]])

    @cached_property
    def _rvec_tvec(self):
        rvec, _ = cv2.Rodrigues(self.R)
        tvec = -self.R @ np.array([0.0, 0.0, self.height_m])
        return rvec, tvec

    # ------------------------------------------------------------------ projections
    def ground_to_image(self, X, Y, Z=0.0, *, distorted: bool = True):
        """Project ground points (metres) to pixel coordinates.

        Parameters
        ----------
        X, Y, Z : array_like
            Ground coordinates in metres (broadcast together).
        distorted : bool
            Apply the lens distortion (the pixel in the captured image) or not
            (the pixel of an ideal pinhole camera).

        Returns
        -------
        u, v : ndarray
            Pixel coordinates, NaN for points behind the camera.

        Examples
        --------
        >>> cam = Camera.paper()
        >>> u, v = cam.ground_to_image(0.0, 1.1)   # where the optical axis meets the ground
        >>> round(float(u), 6), round(float(v), 6)
        (159.5, 119.5)
        """
        X, Y, Z = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (X, Y, Z)))
        shape = X.shape
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
        if pts.size and not np.isfinite(pts).all():
            raise ValueError("ground_to_image: X, Y and Z must be finite")
        if pts.shape[0] == 0:
            return np.empty(shape), np.empty(shape)
        rvec, tvec = self._rvec_tvec
        dist = self.dist_coeffs if distorted else np.zeros(5)
        uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, tvec, self.K, dist)
        uv = uv.reshape(-1, 2)
        behind = (pts - [0.0, 0.0, self.height_m]) @ self.R[2] <= 0
        uv[behind] = np.nan
        return uv[:, 0].reshape(shape), uv[:, 1].reshape(shape)

    def pixel_rays(self, u, v, *, distorted: bool = True) -> np.ndarray:
        """Unit ray directions in the ground frame through pixels ``(u, v)``.

        Returns
        -------
        rays : (..., 3) ndarray
        """
        u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        shape = u.shape
        pix = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
        if distorted and self.has_distortion:
            xy = cv2.undistortPoints(pix, self.K, self.dist_coeffs, None, None, None,
                                     _UNDISTORT_CRITERIA).reshape(-1, 2)
        else:
            xy = np.stack([(pix[:, 0, 0] - self.cx) / self.fx, (pix[:, 0, 1] - self.cy) / self.fy], axis=1)
        rays_cam = np.concatenate([xy, np.ones((xy.shape[0], 1))], axis=1)
        rays = rays_cam @ self.R  # R is orthonormal: R.T @ d, row-wise
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        return rays.reshape(shape + (3,))

    def image_to_ground(self, u, v, *, distorted: bool = True):
        """Intersect the rays through pixels ``(u, v)`` with the ground plane Z = 0.

        Parameters
        ----------
        u, v : array_like
            Pixel coordinates.
        distorted : bool
            Whether ``(u, v)`` are pixels of the distorted (captured) image.

        Returns
        -------
        X, Y : ndarray
            Ground coordinates in metres; NaN for rays at or above the horizon.
        """
        rays = self.pixel_rays(u, v, distorted=distorted)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(rays[..., 2] < 0, -self.height_m / rays[..., 2], np.nan)
        return t * rays[..., 0], t * rays[..., 1]

    def period_px(self, v, row_spacing_m: float, *, distorted: bool = False):
        """Image distance in pixels of ``row_spacing_m`` on the ground at image row ``v``.

        Measured along the centre column, where the ground distance is taken.
        """
        row_spacing_m = check_positive(row_spacing_m, "row_spacing_m")
        v = np.asarray(v, dtype=float)
        X, Y = self.image_to_ground(np.full_like(v, self.cx), v, distorted=distorted)
        u0, _ = self.ground_to_image(X - row_spacing_m / 2, Y, distorted=distorted)
        u1, _ = self.ground_to_image(X + row_spacing_m / 2, Y, distorted=distorted)
        return u1 - u0

    # ------------------------------------------------------------------ remapping
    @cached_property
    def _undistort_maps(self):
        return cv2.initUndistortRectifyMap(
            self.K, self.dist_coeffs, None, self.K, (self.width, self.height), cv2.CV_32FC1
        )

    @cached_property
    def _distort_maps(self):
        h, w = self.size
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
        pix = np.stack([uu.ravel(), vv.ravel()], axis=1).reshape(-1, 1, 2)
        ideal = cv2.undistortPoints(pix, self.K, self.dist_coeffs, None, None, self.K,
                                    _UNDISTORT_CRITERIA).reshape(h, w, 2)
        return ideal[..., 0].astype(np.float32), ideal[..., 1].astype(np.float32)

    def distortion_map(self):
        """For each pixel of the captured (distorted) image, its ideal pinhole pixel.

        Returns
        -------
        map_u, map_v : (H, W) float32 ndarray
            Usable with ``cv2.remap`` on an ideal image; values may fall
            outside the image (barrel distortion sees more than the pinhole).
        """
        mu, mv = self._distort_maps
        return mu.copy(), mv.copy()

    def _remap(self, image, maps, name):
        image = np.asarray(image)
        if image.shape[:2] != self.size:
            raise ValueError(f"{name}: image must have the camera's size {self.size}, got shape {image.shape}")
        if image.dtype not in _REMAP_DTYPES:
            raise ValueError(f"{name}: image must be bool, uint8, uint16, int16, float32 or float64, "
                             f"got dtype {image.dtype}")
        if image.ndim not in (2, 3) or (image.ndim == 3 and not 1 <= image.shape[2] <= _REMAP_MAX_CHANNELS):
            raise ValueError(f"{name}: image must be (H, W) or (H, W, C) with 1 to {_REMAP_MAX_CHANNELS} channels, "
                             f"got shape {image.shape}")
        if image.dtype == np.bool_:
            out = cv2.remap(image.view(np.uint8), *maps, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)
            return out.view(np.bool_)
        return cv2.remap(image, *maps, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)

    def undistort(self, image):
        """Remove the lens distortion from a captured image (or a bool mask).

        The remap maps are built once per camera and cached. Bool masks are
        resampled with nearest neighbour, other images bilinearly.
        """
        if not self.has_distortion:
            return np.array(image, copy=True)
        return self._remap(image, self._undistort_maps, "undistort")

    def distort(self, image):
        """Apply the lens distortion to an ideal pinhole image of the camera's size.

        Pixels that the distorted view sees beyond the ideal image are black.
        """
        if not self.has_distortion:
            return np.array(image, copy=True)
        return self._remap(image, self._distort_maps, "distort")

    # ------------------------------------------------------------------ bird's-eye
    def ground_homography(self, *, x_range_m=(-1.0, 1.0), y_range_m=None, px_per_m: float = 100.0):
        """Homography from ideal (undistorted) image pixels to a bird's-eye view.

        The bird's-eye image covers ``x_range_m`` (left to right, columns) by
        ``y_range_m`` (far at the top row, near at the bottom) at ``px_per_m``.

        Parameters
        ----------
        x_range_m : (float, float)
            Ground X covered, metres.
        y_range_m : (float, float), optional
            Ground Y covered, metres; by default from the ground seen at the
            bottom of the image centre to as far beyond the ground point at the
            image centre (a window centred where the camera looks).
        px_per_m : float
            Resolution of the bird's-eye image.

        Returns
        -------
        H : (3, 3) ndarray
            For ``cv2.warpPerspective(image, H, out_size)``.
        out_size : (int, int)
            (width, height) of the bird's-eye image, OpenCV order.
        """
        px_per_m = check_positive(px_per_m, "px_per_m")
        x0, x1 = (check_finite(v, "x_range_m") for v in x_range_m)
        if y_range_m is None:
            _, y_near = self.image_to_ground(self.cx, self.height - 1, distorted=False)
            _, y_mid = self.image_to_ground(self.cx, self.cy, distorted=False)
            # centred on the ground point at the image centre (camera geometry only);
            # SingleHistogram's window="centre", where the paper warps the whole image
            y_range_m = (float(y_near), 2.0 * float(y_mid) - float(y_near))
        y0, y1 = (check_finite(v, "y_range_m") for v in y_range_m)
        if not (x1 > x0 and y1 > y0 > 0):
            raise ValueError(f"need x_range_m increasing and 0 < y_range_m increasing, got {x_range_m}, {y_range_m}")
        ground = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
        u, v = self.ground_to_image(ground[:, 0], ground[:, 1], distorted=False)
        if not np.isfinite(u).all():
            raise ValueError(f"y_range_m={y_range_m} reaches behind the camera")
        out_w = int(round((x1 - x0) * px_per_m))
        out_h = int(round((y1 - y0) * px_per_m))
        # column = (X - x0) * px_per_m, row = (y1 - Y) * px_per_m
        dst = (np.stack([ground[:, 0] - x0, y1 - ground[:, 1]], 1) * px_per_m).astype(np.float32)
        H = cv2.getPerspectiveTransform(np.stack([u, v], 1).astype(np.float32), dst)
        return H, (out_w, out_h)
