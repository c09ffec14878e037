"""`python -m resmpc.runtime.cli`: the `resmpc` command."""
import sys

from resmpc.runtime.cli import main

sys.exit(main())
