"""`python -m lerobot_juicer.configs NAME`: the same as `juicer-config NAME`."""

from lerobot_juicer.configs import main

main()
