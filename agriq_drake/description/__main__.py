"""``python -m agriq_drake.description``: regenerate the robot's models (see generate.py)."""

import sys

from agriq_drake.description.generate import main

sys.exit(main())
