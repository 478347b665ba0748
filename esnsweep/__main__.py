import sys

from esnsweep.cli import main

sys.exit(main())
