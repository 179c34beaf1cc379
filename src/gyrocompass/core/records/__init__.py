"""Recorded samples in numbers: the columns and flags of a step's rows, rate sources over segments,
and the screening of a record."""
