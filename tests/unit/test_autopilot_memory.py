"""An autopilot process keeps OpenSSL out (3.4 MiB resident in each of a fleet's processes) and
still signs MAVLink with the same SHA-256 keys as a ground station's hashlib (OpenSSL's)."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
from airswarm.live import without_openssl
without_openssl()
from autopilot.mavlink.endpoint import signing_key
from pymavlink.dialects.v20 import common
print(signing_key("a fleet's passphrase").hex())
print(any("libcrypto" in line for line in open("/proc/self/maps")))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_an_autopilot_maps_no_libcrypto_and_derives_the_signing_key_openssl_does():
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, capture_output=True, text=True,
                         timeout=60, check=True).stdout.split()  # fmt: skip
    assert out[0] == hashlib.sha256(b"a fleet's passphrase").hexdigest()
    assert out[1] == "False"
