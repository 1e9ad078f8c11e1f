"""Broken: keeps running after end of file on stdin."""

import time

from _common import JarsWorld, serve

serve(JarsWorld)
time.sleep(60)
