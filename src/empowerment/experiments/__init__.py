"""The paper's figures, one module per figure: each computes its data, then plots it.

- `landscape_files`: a `MeasureSpec` over a 2-D grid or slice, resumable, as labelled netCDF and a figure;
- `episode_files`: one controller episode written as data, a trace figure and a GIF;
- `fig2` … `fig5`: the paper's figures; `reproduce` runs them all and writes a report.
"""
