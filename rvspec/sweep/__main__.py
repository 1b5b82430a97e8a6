"""One sweep run in its own interpreter: ``python -m rvspec.sweep DIR [DURATION]``."""

from rvspec.sweep.runner import child_main

child_main()
