"""``python -m campaigns.worker DIR [STORAGE_URL]``: one worker (see the package docstring)."""

import sys

from . import main

sys.exit(main())
