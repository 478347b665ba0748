import sys

from esnsweep.run.cli import main

sys.exit(main())
