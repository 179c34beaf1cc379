"""``python -m gyrocompass``: the command line."""
import sys

from gyrocompass.cli.main import console_main

if __name__ == "__main__":  # not when a spawned child process imports it
    sys.exit(console_main())
