"""An SDK environment whose code prints to stdout (Python and file-descriptor level): the
server must keep all of it off the protocol stream."""

import os
import sys

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..")))

from vispred_env.examples.jars import JarsWorld  # noqa: E402
from vispred_env.server import serve  # noqa: E402


class Chatty(JarsWorld):
    def __init__(self):
        print("constructing the world")
        os.write(1, b"a C library says hello\n")
        super().__init__()

    def describe(self, settings):
        print("describing")
        return super().describe(settings)

    def execute(self, state, skill_name, args):
        print("executing", skill_name, args)
        sys.stdout.write("more chatter\n")
        os.write(1, b"printf from C\n")
        return super().execute(state, skill_name, args)


if __name__ == "__main__":
    serve(Chatty)
