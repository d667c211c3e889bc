# envmotion.run: torchrun (torch.distributed.run) with a fix for torch 1.13 under Python 3.11 (Debian 12).
# SPDX-License-Identifier: MIT
"""``python3 -m envmotion.run [torchrun options] -m envmotion.train ...`` is ``torchrun``.

Debian 12's python3-torch 1.13 on Python 3.11 cannot start any worker: torchrun parses its
``--redirects`` / ``--tee`` defaults ("0") with ``Std.from_str``, which looks the value up by
iterating the IntFlag ``Std``, and Python 3.11 no longer yields the zero member (nor the
multi-bit ALL) when iterating a flag; the launcher then fails with ``AttributeError: 'NoneType'
object has no attribute 'get'``. This wrapper makes ``Std.from_str`` build the member from the
number and then runs torchrun's own main. With plain torchrun the same is reached by setting
``PET_REDIRECTS=1 PET_TEE=1`` (stdout tee'd through a log file, stderr untouched). Newer torch
releases fixed it; there the wrapper changes nothing.
"""
import re
import sys


def _patch():
    from torch.distributed.elastic.multiprocessing import api
    Std = api.Std
    original = Std.from_str

    def from_str(vm):
        r = original(vm)
        if r is None and re.fullmatch(r"\d", vm):
            return Std(int(vm))
        if isinstance(r, dict) and any(v is None for v in r.values()):
            return {int(i): Std(int(v)) for i, v in (m.split(":") for m in vm.split(","))}
        return r

    Std.from_str = staticmethod(from_str)


def main():
    _patch()
    from torch.distributed.run import main as torchrun_main
    sys.argv[0] = "torchrun"
    torchrun_main()


if __name__ == "__main__":
    main()
