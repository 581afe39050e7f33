"""``python -m compare`` is the ``foam`` command."""

import sys

from .cli import main

sys.exit(main())
