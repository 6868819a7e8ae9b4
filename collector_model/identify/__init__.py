"""Identification and checks: calibration from field data, validation metrics, cross-validation, Monte Carlo."""
