"""Installs the Python packages the tests use as independent checks, only if they are missing.

The tests call these as outside tools: the ROBOTIS `dynamixel-sdk` talks to our emulated servos,
and the `mcap` reader validates our recordings. Versions are pinned so a registry change cannot
turn a green run red.
"""
import importlib.util
import subprocess
import sys

PACKAGES = {"dynamixel_sdk": "dynamixel-sdk==4.1.0", "mcap": "mcap==1.6.0"}

missing = [spec for module, spec in PACKAGES.items() if importlib.util.find_spec(module) is None]
if missing:
    print("installing Python test tools:", " ".join(missing), flush=True)
    subprocess.check_call([sys.executable, "-m", "pip", "install", "--quiet", *missing])
