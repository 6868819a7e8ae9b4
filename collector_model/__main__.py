import sys

from collector_model.cli import main

sys.exit(main())
