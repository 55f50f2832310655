import sys

from mhw.ui.cli import main

sys.exit(main())
