"""``python -m binpick.cli``: the same as the ``binpick`` command."""

import sys

from binpick.cli import main

sys.exit(main())
