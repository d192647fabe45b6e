"""``python -m dyncodegen.studies.verification --out DIR``: the same as ``dyncodegen verify``."""

import sys

from .cli import main

sys.exit(main())
