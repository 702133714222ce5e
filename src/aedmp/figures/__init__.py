"""Figures of the paper (Figs 3-11) and animations.

* :mod:`aedmp.figures.style` -- the one figure style (Agg, IEEE column/page widths,
  caption colours, grey scale) and byte-stable, atomic :func:`~aedmp.figures.style.save_figure`;
* :mod:`aedmp.figures.stick` -- stick figures of CMU skeletons by forward kinematics in a
  fixed projection (poses, filmstrips, overlays);
* :mod:`aedmp.figures.paper_figures` -- one function per paper figure, arrays in, Figure out;
* :mod:`aedmp.figures.animation` -- GIFs with matplotlib's PillowWriter.

The workflow's rule bodies that load the inputs and save the files are in
:mod:`aedmp.steps.figures`.
"""
