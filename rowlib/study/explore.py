"""Interactive exploration of the Lab segmentation thresholds (paper section 2.1).

:class:`SegmentationExplorer` shows an image with its Lab-ellipse mask drawn
over it and four sliders: the target tint (a*, b*) and the two radii. Moving a
slider recomputes the mask with :func:`rowlib.segmentation.segment_lab` and
redraws the overlay. It needs ``ipywidgets`` (in ``environment.txt``) and a
running Jupyter front end to be seen, but works without one: setting a
slider's ``value`` from code updates :attr:`SegmentationExplorer.mask`, which is
how the tests drive it.
"""

from __future__ import annotations

import cv2
import numpy as np

from .._validate import check_rgb
from ..segmentation import DEFAULT_RADIUS_AB, segment_lab, target_tint

__all__ = ["SegmentationExplorer", "overlay_mask"]


def overlay_mask(rgb, mask, *, colour=(0, 255, 0), alpha=0.55):
    """The image with ``mask`` painted over it in ``colour`` (RGB), as in Fig. 1.

    Returns
    -------
    out : (H, W, 3) uint8 ndarray
    """
    check_rgb(rgb)
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != rgb.shape[:2]:
        raise ValueError(f"mask must have the image's shape {rgb.shape[:2]}, got {mask.shape}")
    out = rgb.astype(np.float32)
    out[mask] = (1 - alpha) * out[mask] + alpha * np.asarray(colour, np.float32)
    return out.round().astype(np.uint8)


class SegmentationExplorer:
    """Sliders for the target tint and the ellipse radii, with a live overlay.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 ndarray
        Image to segment.
    target_ab : (float, float), optional
        Initial tint; by default :func:`~rowlib.segmentation.target_tint` of the image.
    radius_ab : (float, float)
        Initial radii (CIE units).

    Attributes
    ----------
    sliders : dict of ipywidgets.FloatSlider
        ``"a"``, ``"b"``, ``"radius_a"``, ``"radius_b"``.
    mask : (H, W) bool ndarray
        The mask for the current slider values.
    widget : ipywidgets.VBox
        What to display in a notebook.
    """

    def __init__(self, rgb, *, target_ab=None, radius_ab=DEFAULT_RADIUS_AB):
        import ipywidgets as widgets  # only needed for the interactive part

        self.rgb = check_rgb(rgb)
        a0, b0 = target_tint(rgb) if target_ab is None else target_ab
        ra, rb = radius_ab
        # one description width for all four, wide enough for the longest name (ipywidgets'
        # default cuts it after a dozen characters), so that the tracks line up
        slider = dict(continuous_update=False, readout_format=".1f",
                      style={"description_width": "16em"}, layout=widgets.Layout(width="40em"))
        self.sliders = {
            "a": widgets.FloatSlider(value=a0, min=-80, max=40, step=0.5, description="target a* (green-magenta)",
                                     tooltip="a* of the ellipse's centre (CIE units)", **slider),
            "b": widgets.FloatSlider(value=b0, min=-40, max=90, step=0.5, description="target b* (blue-yellow)",
                                     tooltip="b* of the ellipse's centre (CIE units)", **slider),
            "radius_a": widgets.FloatSlider(value=ra, min=1, max=60, step=0.5, description="ellipse radius a*",
                                            tooltip="half-axis along a* (CIE units): narrow tells crop from weeds",
                                            **slider),
            "radius_b": widgets.FloatSlider(value=rb, min=1, max=100, step=0.5, description="ellipse radius b*",
                                            tooltip="half-axis along b* (CIE units): wide takes in shade and sun",
                                            **slider),
        }
        self.image = widgets.Image(format="png")
        self.label = widgets.Label()
        for s in self.sliders.values():
            s.observe(self._on_change, names="value")
        self.widget = widgets.VBox([*self.sliders.values(), self.label, self.image])
        self._update()

    @property
    def target_ab(self):
        """Current target tint (a*, b*)."""
        return (self.sliders["a"].value, self.sliders["b"].value)

    @property
    def radius_ab(self):
        """Current radii (ra, rb)."""
        return (self.sliders["radius_a"].value, self.sliders["radius_b"].value)

    def _on_change(self, _change):
        self._update()

    def _update(self):
        self.mask = segment_lab(self.rgb, target_ab=self.target_ab, radius_ab=self.radius_ab)
        shown = overlay_mask(self.rgb, self.mask)
        ok, png = cv2.imencode(".png", cv2.cvtColor(shown, cv2.COLOR_RGB2BGR))
        self.image.value = png.tobytes() if ok else b""
        self.label.value = f"plant pixels: {self.mask.mean():.1%}"
