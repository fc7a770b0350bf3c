"""Experiments: the paper's runs, their metrics, figures and result files.

* :mod:`.metrics`: the one metrics function ``metrics.metrics`` (window and
  norm as arguments) and :func:`run_metrics`, results.json's selection of it
  (Table III's RMSE and more), ``PAPER_TABLE3``;
* :mod:`.outputs`: :func:`provenance`, time series CSV writer and reader;
* :mod:`.results`: the one results.json layout, the writer of a run's
  directory (``save_run``, behind ``SimResult.save`` and ``lindelta
  simulate``) and its loader :func:`load_run`;
* :mod:`.plots`: the figures of any run (``SimResult.plot``; reproduce writes
  them as the paper's Figures 4-7);
* :mod:`.reproduce`: :func:`reproduce` (``lindelta reproduce``) and :func:`format_table`.
"""

from .._lazy import lazy_exports

__all__ = ["PAPER_TABLE3", "run_metrics", "provenance", "read_timeseries_csv",
           "write_timeseries_csv", "reproduce", "format_table", "markdown_table",
           "paper_config", "load_run"]

# each imported on first use: a sweep worker that needs the metrics does not
# import reproduce, the figures and matplotlib
__getattr__, __dir__ = lazy_exports(__name__, {
    "PAPER_TABLE3": "metrics", "run_metrics": "metrics",
    "provenance": "outputs", "read_timeseries_csv": "outputs", "write_timeseries_csv": "outputs",
    "reproduce": "reproduce", "format_table": "reproduce", "markdown_table": "reproduce",
    "paper_config": "reproduce", "load_run": "results"}, globals())
