"""The results as tables, statistics and pictures: the benchmark's tables
(:mod:`agents.reporting.tables`), the statistics over training seeds
(:mod:`agents.reporting.statistics`), the plots (:mod:`agents.reporting.plots`,
:mod:`agents.reporting.robust_plots`) and docs/RESULTS.md (:mod:`agents.reporting.lineup`,
:mod:`agents.reporting.results_doc`)."""
