"""A campaign's results folder: its layout and names, and every way rtahs reads and writes it.

``layout`` names every file and folder, ``identity`` what a run id hashes, ``atomic`` writes
whole files (claimed in the folder's manifest first), ``journal``, ``lock`` and ``manifest`` are
rtahs's own files, ``store`` the time series and tables (Parquet, Arrow, CSV, JSON), ``tables``
the rows of runs.parquet and the per-run tables, and ``verify`` checks that a stored run is what
its run.json says. Below campaign, report and replay: it imports none of them.
"""
