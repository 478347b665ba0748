import sys

from esnsweep.cli.main import main

sys.exit(main())
