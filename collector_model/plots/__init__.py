"""Every plotly figure of the workbench, built from model results."""
