"""Figures and the interactive viewer of the Motion-sphere (paper §III, Figs. 1–10).

* :mod:`motionsphere.viz.sphere_plot` — publication figures of a segment's Motion-sphere
  (matplotlib): :func:`~motionsphere.viz.sphere_plot.plot_sphere` on a 3-D axes and
  :func:`~motionsphere.viz.sphere_plot.plot_sphere_figure` (one sphere, or SHMD and EHMD side by
  side) saved as PNG, SVG or PDF.
* :mod:`motionsphere.viz.avatar_plot` — the avatar (stick figure and parametric ellipsoids) at
  key frames, SHMD and EHMD side by side or superimposed (paper Figs. 6(a), 7(a)).
* :mod:`motionsphere.viz.viewer` — the browser viewer/editor (viser).

Nothing here is imported by ``import motionsphere``; matplotlib and viser are imported inside the
functions that need them, and matplotlib is switched to its non-interactive Agg backend there.
"""
