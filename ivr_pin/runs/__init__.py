"""The experiments: runs that build a World, drive the library through it and write files.

The closed loop and each run the command line offers (track, estimate, compare, fk-table, soak,
sweep, render, bench), their metrics, the writers (plots, video, overlays) and the command line
itself. This package imports the library; no module of the library imports this package.
"""
