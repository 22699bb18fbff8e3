"""What evaluates the core: the paper's experiments on the twin, the check, timing, real images.

Nothing here runs per frame on a cultivator; the per-frame core (``rowlib``'s
top-level modules) never imports this package. Modules:

- :mod:`~rowlib.study.sweeps`: twin frames x table variants, in parallel and cached (sections 2.5, 3.1-3.3);
- :mod:`~rowlib.study.metrics`: precision, r², MAE, bias, confidence (section 2.5);
- :mod:`~rowlib.study.paper`: the paper's Tables 1-9, transcribed, only ever compared against;
- :mod:`~rowlib.study.check`: the reduced reproduction compared with the paper, cell by cell;
- :mod:`~rowlib.study.timing`: time and FLOP per frame (section 3.4, Table 9);
- :mod:`~rowlib.study.crbd`: the Crop Row Benchmark Dataset, a package: ``files`` (loader, ground truth,
  CRDA), ``predictors`` (the self-calibrating fit, the paper's methods on a calibrated camera), ``compare``
  (the methods side by side), ``cli`` (``python -m rowlib.study.crbd``);
- :mod:`~rowlib.study.results`, :mod:`~rowlib.study.plotting`, :mod:`~rowlib.study.explore`:
  where the notebooks write, what they draw, the threshold explorer.

Import the modules themselves (``from rowlib.study import sweeps``): this
package imports nothing on its own, so that ``import rowlib.study.paper`` does
not pull in the twin.
"""
