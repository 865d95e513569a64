"""Test-session settings shared by every test folder."""

from __future__ import annotations

import os
import tempfile

# compiled closed-loop code goes to a cache of this session (hermetic: nothing from an earlier run or the
# developer's ~/.cache is reused, and nothing is left there); set before hydrogrip compiles anything
os.environ["HYDROGRIP_JIT_CACHE"] = tempfile.mkdtemp(prefix="hydrogrip-test-jit-")
