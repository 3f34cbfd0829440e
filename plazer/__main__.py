"""``python3 -m plazer`` is the ``plazer`` command, for machines where pip's script folder is not on PATH."""

import sys

from .cli import main

sys.exit(main())
