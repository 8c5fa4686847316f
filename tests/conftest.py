"""Test-session settings: the CLI's persistent compilation cache stays off (in-process CLI
calls would otherwise switch it on for the whole session and write to the user's cache);
tests/test_cache.py switches it on explicitly, in subprocesses and temporary folders."""

import os

os.environ["JAXSWIM_CACHE_DIR"] = "off"
