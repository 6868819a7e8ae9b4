"""The command line: python -m collector_model COMMAND."""
