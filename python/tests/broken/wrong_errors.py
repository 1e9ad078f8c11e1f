"""Broken: a garbage handle is a -32002 (not -32000), an unknown skill names the wrong field,
and the protocol version is not checked."""

from _common import Dispatcher, JarsWorld, raw_loop
from vispred_env.protocol import ENV_FAILURE, INVALID_PARAMS, ProtocolError


class Sloppy(JarsWorld):
    def _load(self, handle):
        try:
            return JarsWorld._load(handle)
        except ProtocolError:
            raise ProtocolError(ENV_FAILURE, "cannot read the state") from None


class SloppyDispatcher(Dispatcher):
    def _describe(self, params):
        d = self.env.describe(dict(params.get("settings") or {}))
        self._remember(d)
        return d

    def _execute(self, params):
        name = params["skill"]["name"]
        if name.lower() not in ("pick", "putin"):
            raise ProtocolError(INVALID_PARAMS, "no such skill", "skill")
        return Dispatcher._execute(self, params)


raw_loop(SloppyDispatcher(Sloppy()))
