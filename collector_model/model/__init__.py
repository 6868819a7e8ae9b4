"""The physics: Willans-line engine, hydraulics, HST drive, governor droop, simulation, ASABE D497.7, field work."""
