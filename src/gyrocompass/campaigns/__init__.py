"""Monte-Carlo campaigns: many simulated runs of an experiment, with nothing written to disk,
every estimator of a run scored on the same measurements (:mod:`.runs`)."""
