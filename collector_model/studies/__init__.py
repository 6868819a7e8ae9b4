"""Analyses on the calibrated model: maps, fuel-optimal operation, regression, scenario comparison, duty cycles."""
