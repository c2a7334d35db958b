import sys

from drake_insert.cli import main

sys.exit(main())
