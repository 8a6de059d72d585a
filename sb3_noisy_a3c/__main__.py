import sys

from sb3_noisy_a3c.cli import main

sys.exit(main())
