import sys

from bt_grasp.cli import main

sys.exit(main())
