import sys

from minave.cli import main

sys.exit(main())
