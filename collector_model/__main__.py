import sys

from collector_model.cli.main import main

sys.exit(main())
