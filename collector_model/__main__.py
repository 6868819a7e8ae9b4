import sys

if sys.argv[1:2] == ["logs"]:  # the logs commands without the rest of the command line's imports
    from collector_model.cli.log_main import main
else:
    from collector_model.cli.main import main

sys.exit(main())
