"""The training loop and its parts (``trainer``, ``parts``, ``rundir``, ``evaluate``, ``checkpoint``, ...).

``srl.train(...)`` is also the Python API's training call (srl/api.py): importing this package sets the
attribute ``srl.train`` to it, so the package itself is made callable rather than have a function that the
first import of ``srl.train.trainer`` would shadow.
"""

import sys
import types


class _CallablePackage(types.ModuleType):
    def __call__(self, *args, **kwargs):
        from srl.api import train

        return train(*args, **kwargs)


sys.modules[__name__].__class__ = _CallablePackage
