"""``python -m breakdem``: the command line (:mod:`breakdem.cli`)."""

import sys

from breakdem.cli import main

sys.exit(main())
