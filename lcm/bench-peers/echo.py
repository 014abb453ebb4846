"""Raw echo responder for lcm/benches/pingpong.rs, with the official Python lcm module.

Every message on PING is republished unchanged on PONG from inside the handler. Exits with 0
on a message on STOP or after MAX echoes, with 2 after IDLE_MS milliseconds without any message
(so an orphan never lingers).

    python echo.py [URL [MAX [IDLE_MS]]]      MAX 0 = unlimited (default), IDLE_MS default 10000
"""

import sys

import lcm


def main() -> int:
    url = sys.argv[1] if len(sys.argv) > 1 else "udpm://239.255.76.67:7667?ttl=0"
    max_echoes = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    idle_ms = int(sys.argv[3]) if len(sys.argv) > 3 else 10000

    lc = lcm.LCM(url)
    echoed = 0
    stop = False

    def on_ping(channel, data):
        nonlocal echoed
        lc.publish("PONG", data)
        echoed += 1

    def on_stop(channel, data):
        nonlocal stop
        stop = True

    lc.subscribe("PING", on_ping)
    lc.subscribe("STOP", on_stop)
    while not stop and (max_echoes <= 0 or echoed < max_echoes):
        if lc.handle_timeout(idle_ms) == 0:
            print(f"echo.py: no message for {idle_ms} ms, exiting", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
