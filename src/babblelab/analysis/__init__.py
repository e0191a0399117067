"""Analysis of exported (real or simulated) BabbleLab studies.

- ``stats``: two-group tests (Welch's t + Hedges' g, Mann–Whitney U + rank-biserial r, bootstrap);
  Cronbach's alpha.
- ``survival``: Kaplan–Meier, median survival with CI, log-rank (time to 90 % MAR).
- ``metrics``: MAR curves, SAM, Likert and Godspeed descriptives computed from export tables.
- ``load``: reading an export folder (database URLs plug in through a hook).
- ``figures``: the seed paper's Fig. 3, Fig. 4 and the survival curves.
- ``report``: ``analyze(...)``, which writes report.html, figures, tables and stats.json.
"""
