"""``python -m dyncodegen`` is the ``dyncodegen`` command."""

import sys

from .cli import main

sys.exit(main())
