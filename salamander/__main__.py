"""Allow ``python -m salamander``."""

import sys

from salamander.cli import main

sys.exit(main())
