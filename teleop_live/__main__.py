import sys

from teleop_live.cli import main

sys.exit(main())
