import sys

from mgslam.cli import main

sys.exit(main())
