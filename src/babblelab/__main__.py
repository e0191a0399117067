"""``python -m babblelab …`` is the same as the ``babblelab`` command."""

from babblelab.cli import console

console()
