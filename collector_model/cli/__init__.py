"""The command line, python -m collector_model COMMAND (its interface is the commands, documented by --help)."""
