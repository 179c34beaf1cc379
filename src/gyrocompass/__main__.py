"""``python -m gyrocompass``: the command line."""
import sys

from gyrocompass.cli.main import main

sys.exit(main())
