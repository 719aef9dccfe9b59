"""``python -m slosh``: the ``slosh`` command."""
import sys

from .cli import main

sys.exit(main())
