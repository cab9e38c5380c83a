import sys

from mvmocap.cli import main

sys.exit(main())
