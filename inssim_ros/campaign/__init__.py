"""Monte-Carlo campaigns: many runs of scenario -> sample stream -> filter -> evaluation, on Dask.

``plan`` reads a campaign file into runs (pure; no Dask), ``runner`` does one run (what a worker
executes), ``results`` keeps the rows (Parquet), ``summary`` draws the page, ``cluster`` hands the
runs to Dask distributed. Only ``cluster`` and ``results`` import the optional ``campaign`` extras
(``dask[distributed]``, ``pyarrow``).
"""
