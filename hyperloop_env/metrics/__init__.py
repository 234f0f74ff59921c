"""The shared evaluator and its metrics: comfort criteria, spectra, statistics, rollouts, suite scores.

:mod:`.criteria` (UTACV, ISO 2631, EN 12299, Sperling as data), :mod:`.spectra` (PSDs measured
and predicted), :mod:`.stats` (summaries over seeds), :mod:`.evaluation` (one rollout and its
metrics for any controller), :mod:`.scores` (normalised scores and rliable aggregates).
"""
