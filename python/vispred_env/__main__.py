"""``python3 -m vispred_env``: says what the package offers and how to run it."""

import sys

HELP = """\
vispred-env: environments for vispred's protocol (docs/env-protocol.md, version 1).

  python3 -m vispred_env.check "CMD ARGS"         check an environment against the protocol
  python3 -m vispred_env.check -- CMD ARGS...     (the same, the command as separate words)
  python3 -m vispred_env.examples.jars            serve the example world on stdin/stdout

Write an environment: subclass vispred_env.Environment and call vispred_env.serve(YourWorld);
see python/README.md and the docstring of vispred_env.examples.jars."""


def main() -> int:
    print(HELP)
    return 0


if __name__ == "__main__":
    sys.exit(main())
