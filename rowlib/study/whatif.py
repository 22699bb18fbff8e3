"""What-ifs: the reduced reproduction check re-run under choices the paper leaves open (beyond the paper).

A what-if is data, not code: a :class:`WhatIf` names its table and holds
cases, each a :class:`Case` of overrides (of the twin's
:class:`~rowlib.twin.TwinConfig`, of other :class:`~rowlib.study.sweeps.Sweep`
fields such as the lens or the plant size, or options added to some of the
seven table variants). One runner, :func:`run_whatif`, runs the reduced check
of ``make check`` (:func:`rowlib.study.check.reproduce_summary` and
:func:`~rowlib.study.check.check_report`) once per case and returns one row
per case. :func:`whatif_sets` gives the sets that notebook 09 runs (``make
whatif`` at the check's size, ``make figures`` at a small one); the findings
are written beside their tables in that notebook.

None of these cases is ever used for the reproduction: the twin's and the
methods' defaults stay what the README's table of open choices says.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
from scipy.optimize import brentq

from .._validate import check_below, check_int, check_positive
from ..camera import PAPER_DIST, Camera
from ..twin.field import PLANT_MODELS, WEED_DIAMETER_M, TwinConfig, check_weed_diameter
from .sweeps import SERIES, Sweep, run_sweep_groups
from .variants import VARIANTS

__all__ = ["Case", "WhatIf", "whatif_sets", "run_whatif", "case_options", "centre_column_y",
           "ground_yaw_for_image_angle", "EXTRAS"]


@dataclasses.dataclass(frozen=True)
class Case:
    """One case of a what-if.

    Attributes
    ----------
    columns : dict
        What the case's row of the table shows before the check's columns
        (the values the case runs with, defaults included), column -> value.
    twin : dict
        Settings of :class:`~rowlib.twin.TwinConfig` to change.
    sweep : dict
        Other fields of :class:`~rowlib.study.sweeps.Sweep` to change
        (``lens_dist``, ``plant_scale``).
    variants : dict
        The paper's algorithm label (``"Hists"``, ``"Hist"``, ``"Pattern"``)
        -> options added to every variant of it (``{"Pattern":
        {"plant_width_factor": 0.8}}``).
    """

    columns: dict
    twin: dict = dataclasses.field(default_factory=dict)
    sweep: dict = dataclasses.field(default_factory=dict)
    variants: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        TwinConfig.from_settings(**self.twin)           # an unknown or bad setting fails here
        fields = {f.name for f in dataclasses.fields(Sweep)} - {"twin", "variants", "crop", "condition",
                                                                "offsets_m", "per_offset", "seed"}
        unknown = sorted(set(self.sweep) - fields)
        if unknown:
            raise ValueError(f"unknown sweep options {unknown}; a case may set {sorted(fields)}")
        algorithms = {v.algorithm for v in VARIANTS}
        unknown = sorted(set(self.variants) - algorithms)
        if unknown:
            raise ValueError(f"unknown algorithms {unknown} in variants; the tables' are {sorted(algorithms)}")


@dataclasses.dataclass(frozen=True)
class WhatIf:
    """A named set of cases and the table it makes.

    Attributes
    ----------
    table : str
        Name of the CSV table (``beyond_yaw_pivot`` ...).
    label : str
        Header of the table's first column, which holds the case names.
    cases : dict
        Case name -> :class:`Case`; the first is usually the default.
    extra : str, optional
        A key of :data:`EXTRAS`: more columns computed from each case's summary.
    """

    table: str
    label: str
    cases: dict
    extra: str | None = None

    def __post_init__(self):
        if not self.cases:
            raise ValueError(f"what-if {self.table!r} must hold at least one case")
        if self.extra is not None and self.extra not in EXTRAS:
            raise ValueError(f"extra must be one of {sorted(EXTRAS)}, got extra={self.extra!r}")
        clashing = sorted(name for name, case in self.cases.items() if self.label in case.columns)
        if clashing:
            # the case's column would overwrite the case names in the table's first column
            raise ValueError(f"what-if {self.table!r}: label={self.label!r} is also a column of the cases "
                             f"{clashing}; name the label or the column otherwise")

    def first(self, n_cases: int) -> "WhatIf":
        """This what-if with its first ``n_cases`` cases only (all of them for 0)."""
        n_cases = check_int(n_cases, "n_cases", 0)
        if n_cases == 0:
            return self
        return dataclasses.replace(self, cases=dict(list(self.cases.items())[:n_cases]))


def case_options(case: Case) -> dict:
    """Keyword arguments of :func:`rowlib.study.check.paper_sweeps` for ``case``."""
    options = dict(case.sweep)
    if case.twin:
        options["twin"] = dict(case.twin)
    if case.variants:
        options["variants"] = tuple(v.with_options(**case.variants[v.algorithm]) if v.algorithm in case.variants
                                    else v for v in VARIANTS)
    return options


def run_whatif(whatif: WhatIf, *, per_offset: int = 12, step_m: float = 0.02, seed: int = 0, workers=None,
               progress: bool = False) -> pd.DataFrame:
    """The reduced check once per case of ``whatif``: one row per case.

    Columns: ``whatif.label`` (the case names), each case's ``columns``,
    ``within_tolerance`` (fraction of the counted cells), ``table_N`` for each
    counted table, one boolean column per claim of the paper, ``passed``, then
    the ``extra`` columns. The sizes are those of ``make check`` by default.
    """
    from .check import check_report, paper_sweeps, summarize_tables   # check builds on the sweeps, as this module

    plans = [paper_sweeps(per_offset=per_offset, step_m=step_m, seed=seed, **case_options(case))
             for case in whatif.cases.values()]
    # one pool for every case
    frames = run_sweep_groups(plans, workers=workers, progress=progress)
    rows = []
    for (name, case), case_rows in zip(whatif.cases.items(), frames):
        summary = summarize_tables(case_rows)
        report, verdict = check_report(summary)
        claims = report[report["table"] == "claim"]
        row = {whatif.label: name} | dict(case.columns)
        row["within_tolerance"] = verdict["fraction_within_tolerance"]
        row |= {f"table_{int(t)}": frac for t, frac in sorted(verdict["per_table"].items(), key=lambda kv: int(kv[0]))}
        row |= {claim: bool(ok) for claim, ok in zip(claims["algorithm"], claims["ok"])}
        row["passed"] = verdict["passed"]
        if whatif.extra is not None:
            row |= EXTRAS[whatif.extra](summary)
        rows.append(row)
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------- extra columns
def _hists_with_dist_weed_mm(summary: pd.DataFrame) -> dict:
    """Mean precision (mm) of Hists/With Dist. over the weed columns of Tables 1 and 3, per crop."""
    out = {}
    for crop in ("maize", "soybean"):
        cells = [summary.loc[(crop, cond, "Hists", "With Dist."), "precision_mm"] for cond in SERIES["weed"]
                 if (crop, cond, "Hists", "With Dist.") in summary.index]
        out[f"hists_with_dist_weed_mm_{crop}"] = float(np.mean(cells)) if cells else float("nan")
    return out


def _pattern_all_weed_ends_mm(summary: pd.DataFrame) -> dict:
    """Precision (mm) of Pattern/All Lines at the least and the most weeds (Tables 1 and 3), per crop."""
    out = {}
    for crop in ("maize", "soybean"):
        for cond in (SERIES["weed"][0], SERIES["weed"][-1]):
            key = (crop, cond, "Pattern", "All Lines")
            out[f"pattern_all_{cond}_mm_{crop}"] = (float(summary.loc[key, "precision_mm"]) if key in summary.index
                                                    else float("nan"))
    return out


#: Extra columns a what-if may add: name -> function of the case's summary.
EXTRAS = {"hists_with_dist_weed_mm": _hists_with_dist_weed_mm, "pattern_all_weed_ends_mm": _pattern_all_weed_ends_mm}


# ---------------------------------------------------------------------- geometry of the cases
def centre_column_y(camera: Camera, v: float) -> float:
    """Ground distance Y seen at image row ``v`` of the centre column (ideal lens), metres."""
    return float(camera.image_to_ground(camera.cx, v, distorted=False)[1])


def ground_yaw_for_image_angle(camera: Camera, image_angle_deg: float) -> float:
    """Ground yaw (degrees) of a row through the image centre's ground point whose image there
    turns ``image_angle_deg`` from the vertical (ideal lens).

    Examples
    --------
    >>> round(ground_yaw_for_image_angle(Camera.paper(), 5.0), 2)   # the image stretches the yaw
    3.7
    """
    target = check_below(image_angle_deg, "image_angle_deg", 0.0, 45.0)
    y0 = centre_column_y(camera, camera.cy)
    dy = 1e-3

    def image_angle(yaw_deg):
        t = np.tan(np.radians(yaw_deg))
        u, v = camera.ground_to_image(np.array([-t * dy, t * dy]), np.array([y0 - dy, y0 + dy]), distorted=False)
        return float(np.degrees(np.arctan2(u[1] - u[0], v[0] - v[1]))) - target

    return 0.0 if target == 0.0 else float(brentq(image_angle, 0.0, 60.0, xtol=1e-9))


# ---------------------------------------------------------------------- the sets
def whatif_sets(camera: Camera | None = None) -> dict:
    """The what-ifs of notebook 09, short name -> :class:`WhatIf`, for the paper's camera by default.

    - ``pivots``: the rows yawed about other points than the image centre's
      ground point (the camera's foot, the nearest and farthest ground of the
      centre column, 0.2 m beyond the centre);
    - ``yaw``: smaller yaws (none, 2.5 degrees, the paper's 5 degrees read in
      the image rather than on the ground);
    - ``estimators``: the histogram methods with our estimators in place of
      the paper's words (the phase of the folded histogram's fundamental for
      its maximum, the circular mean of the band phases for their plain mean,
      a bird's-eye window centred on the image centre's ground point for the
      whole image), one at a time and all three;
    - ``lens``: an ideal lens and one 1.5 times as strong as the default;
    - ``width``: pattern templates 0.9-0.5 times the crop's plant width;
    - ``volume``: pattern templates of the ground band of the crop's plant
      width (no height) in place of its plant volume;
    - ``combined``: the pivot 0.2 m beyond the centre and templates 0.8 or
      0.7 times as wide (the closest choices with ground-band templates), joined;
    - ``noise``: plants with less dither and rotation, symmetric, without yaw;
    - ``weeds``: the same cover made of smaller or larger weeds;
    - ``sizes``: plants 0.75 and 1.25 times the crop's size;
    - ``plants``: the twin's plants standing upright (as the pattern
      templates' plant volume has them) or seen from straight above, in
      place of the camera's view laid flat.
    """
    cam = Camera.paper() if camera is None else camera
    centre_m = centre_column_y(cam, cam.cy)                    # the twin's default pivot
    bottom_m, top_m = centre_column_y(cam, cam.size[0] - 1), centre_column_y(cam, 0)
    beyond_m = centre_m + 0.2
    default_yaw = TwinConfig().vp_noise_deg
    defaults = TwinConfig()

    pivots = {"camera foot": 0.0, "image bottom": bottom_m, "image centre (default)": None,
              "0.2 m beyond the centre": beyond_m, "image top": top_m}
    yaws = {"no yaw": 0.0, "2.5 deg on the ground": 2.5, "5 deg in the image": ground_yaw_for_image_angle(cam, 5.0),
            "5 deg on the ground (default)": None}
    k1, k2 = PAPER_DIST[:2]
    # the strongest round step that keeps the lens one-to-one out to the image corners (twice the
    # default folds the corners back, which Camera refuses)
    lenses = {"ideal lens": (0.0,) * 5, "default": None,
              "1.5 times the default": (1.5 * k1, 1.5 * k2, 0.0, 0.0, 0.0)}
    widths = {"the crop's plant width (default)": None, **{f"{f:.1f} of it": f for f in (0.9, 0.8, 0.7, 0.6, 0.5)}}
    clean = dict(plant_dither_m=0.0, plant_rotation_deg=0.0)
    noise = {"as drawn (default)": {},
             "slight: dither 6 mm, rotation 4 deg": dict(plant_dither_m=0.006, plant_rotation_deg=4.0),
             "no dither, no rotation": clean,
             "none of the three (symmetric sprites too)": clean | dict(mirrored_plants=True),
             "none of the three, and no yaw": clean | dict(mirrored_plants=True, vp_noise_deg=0.0)}
    weeds = {"0.05-0.30 m (default)": None, "small: 0.02-0.10 m": (0.02, 0.10), "large: 0.10-0.40 m": (0.10, 0.40)}
    sizes = {"as the crop's (default)": None, "0.75 of it": 0.75, "1.25 of it": 1.25}
    plant_models = {f"{defaults.plants} (default)": defaults.plants,
                    **{model: model for model in PLANT_MODELS if model != defaults.plants}}

    def pattern_width(factor):
        return {} if factor is None else {"Pattern": {"plant_width_factor": check_positive(factor, "factor")}}

    # the histograms with our estimators: (fundamental, circular, centred window) flags
    estimators = {"the paper's words (default)": (0, 0, 0), "phase of the fundamental": (1, 0, 0),
                  "circular mean of the bands": (0, 1, 0), "window centred on the image centre": (0, 0, 1),
                  "all three of ours": (1, 1, 1)}

    def hist_options(fundamental, circular, centred):
        hists = dict(peak="fundamental") if fundamental else {}
        hists |= dict(average="circular") if circular else {}
        hist = dict(peak="fundamental") if fundamental else {}
        hist |= dict(window="centre") if centred else {}
        return {name: opts for name, opts in (("Hists", hists), ("Hist", hist)) if opts}
    combined = {"default": (1.0, None, None),
                "pivot 0.2 m beyond the centre, templates 0.8 wide": (0.8, beyond_m, None),
                "pivot 0.2 m beyond the centre, templates 0.7 wide": (0.7, beyond_m, None),
                "no yaw, templates 0.8 wide": (0.8, None, 0.0)}
    weed_ranges = {name: WEED_DIAMETER_M if d is None else check_weed_diameter(d) for name, d in weeds.items()}

    def _twin(**settings):
        return {name: value for name, value in settings.items() if value is not None}

    return {
        "pivots": WhatIf("beyond_yaw_pivot", "pivot", {
            name: Case({"yaw_pivot_m": centre_m if p is None else float(p)}, twin=_twin(yaw_pivot_m=p))
            for name, p in pivots.items()}),
        "yaw": WhatIf("beyond_yaw_range", "yaw", {
            name: Case({"vp_noise_deg": default_yaw if r is None else float(r)}, twin=_twin(vp_noise_deg=r))
            for name, r in yaws.items()}),
        "estimators": WhatIf("beyond_hist_estimators", "estimators", {
            name: Case({"fundamental": float(f), "circular_mean": float(c), "centred_window": float(w)},
                       variants=hist_options(f, c, w))
            for name, (f, c, w) in estimators.items()}),
        "lens": WhatIf("beyond_lens", "lens", {
            name: Case({"k1": PAPER_DIST[0] if d is None else float(d[0])},
                       sweep={} if d is None else {"lens_dist": d})
            for name, d in lenses.items()}, extra="hists_with_dist_weed_mm"),
        "width": WhatIf("beyond_template_width", "width", {
            name: Case({"factor": 1.0 if f is None else float(f)}, variants=pattern_width(f))
            for name, f in widths.items()}, extra="pattern_all_weed_ends_mm"),
        "volume": WhatIf("beyond_template_volume", "templates", {
            "the crop's plant volume (default)": Case({"height_factor": 1.0}),
            "the ground band of its width": Case({"height_factor": 0.0},
                                                 variants={"Pattern": {"plant_height_factor": 0.0}})},
            extra="pattern_all_weed_ends_mm"),
        "combined": WhatIf("beyond_combined", "case", {
            name: Case({"factor": factor, "yaw_pivot_m": centre_m if pivot is None else pivot,
                        "vp_noise_deg": default_yaw if yaw is None else yaw},
                       twin=_twin(yaw_pivot_m=pivot, vp_noise_deg=yaw),
                       variants=pattern_width(None if factor == 1.0 else factor))
            for name, (factor, pivot, yaw) in combined.items()}, extra="pattern_all_weed_ends_mm"),
        "noise": WhatIf("beyond_plant_noise_check", "case", {
            name: Case({key: getattr(dataclasses.replace(defaults, **settings), key)
                        for key in ("plant_dither_m", "plant_rotation_deg", "mirrored_plants", "vp_noise_deg")},
                       twin=settings)
            for name, settings in noise.items()}, extra="pattern_all_weed_ends_mm"),
        "weeds": WhatIf("beyond_weed_size", "weeds", {
            name: Case({"weed_diameter_min_m": weed_ranges[name][0], "weed_diameter_max_m": weed_ranges[name][1]},
                       twin=_twin(weed_diameter_m=d))
            for name, d in weeds.items()}, extra="pattern_all_weed_ends_mm"),
        "sizes": WhatIf("beyond_plant_size", "plants", {
            name: Case({"plant_scale": 1.0 if f is None else check_positive(f, "plant_scale")},
                       sweep={} if f is None else {"plant_scale": f})
            for name, f in sizes.items()}, extra="pattern_all_weed_ends_mm"),
        "plants": WhatIf("beyond_plant_model", "case", {
            name: Case({"plants": model}, twin={} if model == defaults.plants else {"plants": model})
            for name, model in plant_models.items()}, extra="pattern_all_weed_ends_mm"),
    }
