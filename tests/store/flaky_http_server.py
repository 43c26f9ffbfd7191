#!/usr/bin/env python3
"""A small HTTP file server with Range support that misbehaves on purpose, for the transport
tests and the cold-render bench: the first --fail GET requests answer 503, and every request
waits --delay-ms first (a slow link). Serves --root, or forwards to --upstream (a delaying
proxy in front of a real server), on 127.0.0.1:--port until killed."""
import argparse
import http.client
import http.server
import urllib.parse
import os
import re
import threading
import time


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--root")
    ap.add_argument("--upstream", help="http://HOST:PORT to forward to instead of serving --root")
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--fail", type=int, default=0)
    ap.add_argument("--delay-ms", type=float, default=0)
    a = ap.parse_args()
    lock = threading.Lock()
    local = threading.local()  # one upstream connection per handler thread, kept alive
    state = {"failures_left": a.fail}

    class Handler(http.server.BaseHTTPRequestHandler):
        protocol_version = "HTTP/1.1"

        def log_message(self, *args):
            pass

        def reply(self, code, body=b"", headers=()):
            self.send_response(code)
            for k, v in headers:
                self.send_header(k, v)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)

        def do_GET(self):
            if a.delay_ms:
                time.sleep(a.delay_ms / 1000)
            with lock:
                fail = state["failures_left"] > 0
                state["failures_left"] -= 1 if fail else 0
            if fail:
                return self.reply(503, b"busy\n")
            if a.upstream:
                return self.forward()
            path = os.path.join(a.root, self.path.split("?")[0].lstrip("/"))
            if not os.path.isfile(path):
                return self.reply(404, b"not found\n")
            size = os.path.getsize(path)
            m = re.fullmatch(r"bytes=(\d+)-(\d*)", self.headers.get("Range", ""))
            with open(path, "rb") as f:
                if not m:
                    return self.reply(200, f.read())
                lo = int(m.group(1))
                hi = min(int(m.group(2)) if m.group(2) else size - 1, size - 1)
                if lo >= size:
                    return self.reply(416, b"", [("Content-Range", f"bytes */{size}")])
                f.seek(lo)
                body = f.read(hi - lo + 1)
            self.reply(206, body, [("Content-Range", f"bytes {lo}-{hi}/{size}")])

        def forward(self):
            up = urllib.parse.urlsplit(a.upstream)
            if not hasattr(local, "conn"):
                local.conn = http.client.HTTPConnection(up.hostname, up.port, timeout=30)
            hdrs = {k: v for k, v in self.headers.items() if k.lower() in ("range", "authorization")}
            local.conn.request(self.command, self.path, headers=hdrs)
            r = local.conn.getresponse()
            body = r.read()
            keep = [(k, v) for k, v in r.getheaders() if k.lower() in ("content-range", "content-type")]
            self.reply(r.status, body, keep)

        do_HEAD = do_GET

    class Server(http.server.ThreadingHTTPServer):
        # The default listen backlog of 5 drops the connections a client opens at once beyond
        # it, whose SYN is then resent a second later: parallel range requests stalled so.
        request_queue_size = 128

    server = Server(("127.0.0.1", a.port), Handler)
    server.daemon_threads = True
    server.serve_forever()


if __name__ == "__main__":
    main()
