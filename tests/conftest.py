"""Test-wide settings: hypothesis runs derandomised (the same examples on every run and machine), and
Ctrl-C reaches the processes the tests interrupt."""

import signal

from hypothesis import settings

settings.register_profile("armd", derandomize=True, database=None, deadline=None)
settings.load_profile("armd")

# A shell without job control starts a background command with SIGINT ignored, and every process under
# it inherits that: the CLI processes that tests interrupt with SIGINT (teach, record, reach, follow) would
# then ignore it and hang. A Python handler here is reset to the default on exec, so they get Ctrl-C again.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
