"""``mfp_train_np``: the numpy-only modules of training/mfp_train as a package of their own, for the
tests that run without torch (``mfp_train/__init__.py`` imports it)."""

import os
import sys
import types

_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "mfp_train")
if "mfp_train_np" not in sys.modules:
    _pkg = types.ModuleType("mfp_train_np")
    _pkg.__path__ = [_DIR]
    sys.modules["mfp_train_np"] = _pkg
