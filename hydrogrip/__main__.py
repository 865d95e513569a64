import sys

from hydrogrip.cli import main

sys.exit(main())
