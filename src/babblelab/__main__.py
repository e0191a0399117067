"""``python -m babblelab …`` is the same as the ``babblelab`` command."""

import sys

from babblelab.cli import main

sys.exit(main())
