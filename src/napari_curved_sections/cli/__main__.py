"""``python -m napari_curved_sections.cli flatten ...``."""

import sys

from . import main

sys.exit(main())
