"""Sources of episodes and the one runner that writes them as LeRobot datasets.

Generators own the terminal: one progress bar with episodes, success rate and frames/s. `datasets`
would draw another for a step of every saved episode (and LeRobot turns them back on whenever it loads
a dataset), so they are switched off through `datasets`' own setting, read when it is first imported;
a value the user set stays as it is, and only the warning our setting causes is filtered. Importing the
plugin for `lerobot-train` does not import this package.
"""

import os
import warnings

if os.environ.setdefault("HF_DATASETS_DISABLE_PROGRESS_BARS", "1") == "1":
    warnings.filterwarnings("ignore", message="Cannot enable progress bars", category=UserWarning)
