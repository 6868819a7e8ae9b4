import gc
import sys

from collector_model.cli.main import main

status = main()
# Everything still alive lives until the process ends: its exit need not search it for garbage cycles (0.3 s of
# CPU with pandas, pyarrow and scipy imported).
gc.freeze()
sys.exit(status)
