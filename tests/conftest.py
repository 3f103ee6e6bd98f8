import os

os.environ.setdefault("MUJOCO_GL", "disable")
os.environ.setdefault("WANDB_MODE", "disabled")

import signal

# A suite started in the background (nohup, `&`) inherits SIGINT ignored, and the tests of
# Ctrl-C need Python's own handler, as an interactive shell gives it.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
