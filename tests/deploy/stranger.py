"""An agent the robots must not obey: it logs in with its own account and sends a valid request.

``python tests/deploy/stranger.py HOST PORT JID PASSWORD TO``: prints ``stranger: ready``, sends one
well-formed task request to ``TO`` and prints every reply it gets in 5 s as a JSON line.
"""

from __future__ import annotations

import asyncio
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from marlax.deploy import fipa, xmpp  # noqa: E402


class Stranger(fipa.FipaAgent):
    async def on_message(self, acl: fipa.Acl) -> None:
        print(json.dumps({"performative": acl.performative, "content": dict(acl.content)}), flush=True)


async def main(host: str, port: str, jid: str, password: str, to: str) -> None:
    agent = Stranger(jid, password, xmpp.XmppAddress(host, int(port)), trusted=[to])
    await agent.connect()
    print("stranger: ready", flush=True)
    content = {"task_id": "e0000-outbound-robot0", "model": "outbound", "episode": 0, "time_limit_s": 5.0}
    await agent.send_acl(to, fipa.Acl(fipa.REQUEST, "forged:e0000", content, reply_by=time.time() + 5))
    await asyncio.sleep(5.0)
    await agent.shutdown()


if __name__ == "__main__":
    asyncio.run(main(*sys.argv[1:6]))
