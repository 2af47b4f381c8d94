"""Sends a list of HTTP requests with Python's own client (http.client) and
prints what came back, so the web console's tests check its HTTP side with a
client the project did not write.

Usage: http_probe.py STEPS.json

STEPS.json: {"base": "http://IP:PORT", "steps": [STEP, ...]}; each STEP is
  {"name": str, "method": "GET"|"POST"|..., "path": "/api/...",
   "headers": {str: str}, "body": str (sent as UTF-8; optional),
   "wait_for": str (optional: repeat the request until the body holds it),
   "timeout": seconds (optional, default 10: for connecting and for wait_for)}
A step whose server does not accept connections yet is retried until its
timeout. Streams (text/event-stream) are read up to their first event only.
Prints one JSON object: {name: {"status", "headers", "body", "json"}}; exits
1 naming the step when one cannot complete in its timeout.
"""

import http.client
import json
import sys
import time
import urllib.parse


def send(base, step, timeout):
    url = urllib.parse.urlsplit(base)
    conn = http.client.HTTPConnection(url.hostname, url.port, timeout=timeout)
    try:
        body = step.get("body")
        conn.request(
            step["method"],
            step["path"],
            body=None if body is None else body.encode(),
            headers=step.get("headers", {}),
        )
        response = conn.getresponse()
        headers = {k.lower(): v for k, v in response.getheaders()}
        if headers.get("content-type", "").startswith("text/event-stream"):
            lines = []
            while True:
                line = response.readline().decode()
                if line in ("", "\n", "\r\n"):
                    break
                lines.append(line.rstrip("\r\n"))
            text = "\n".join(lines)
        else:
            text = response.read().decode(errors="replace")
        return response.status, headers, text
    finally:
        conn.close()


def run(base, step):
    timeout = float(step.get("timeout", 10))
    until = time.monotonic() + timeout
    last = None
    while time.monotonic() < until:
        try:
            status, headers, text = send(base, step, timeout)
        except (ConnectionError, OSError) as e:
            last = f"no connection: {e}"
            time.sleep(0.2)
            continue
        if "wait_for" in step and step["wait_for"] not in text:
            last = f"{status}: {text[:300]}"
            time.sleep(0.2)
            continue
        try:
            parsed = json.loads(text)
        except ValueError:
            parsed = None
        return {"status": status, "headers": headers, "body": text, "json": parsed}
    sys.exit(f"http_probe: step {step['name']!r} did not complete in {timeout} s (last: {last})")


def main():
    with open(sys.argv[1]) as f:
        plan = json.load(f)
    results = {step["name"]: run(plan["base"], step) for step in plan["steps"]}
    json.dump(results, sys.stdout)


if __name__ == "__main__":
    main()
