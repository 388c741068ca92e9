#!/usr/bin/env python3
"""Groups the answers of a Schemathesis run (its NDJSON report) by root cause.

Schemathesis reports one failure per operation and check; this lists every distinct
(operation, status, JSON Pointer, message) among the answers that failed a check, with the first
request body that triggered it, so each root cause is seen once. Stdlib only.

    schemathesis_summary.py REPORT.ndjson
"""

import base64
import json
import re
import sys
from collections import Counter


def text(x):
    if isinstance(x, dict) and "$base64" in x:
        return base64.b64decode(x["$base64"]).decode("utf-8", "replace")
    if x is None:
        return ""
    return x if isinstance(x, str) else json.dumps(x)


def main(path):
    groups = Counter()
    first = {}
    checks = Counter()
    with open(path) as f:
        for line in f:
            ev = json.loads(line)
            sf = ev.get("ScenarioFinished")
            if not sf:
                continue
            rec = sf["recorder"]
            for cid, results in rec.get("checks", {}).items():
                failed = [r["name"] for r in results if r.get("status") == "failure"]
                if not failed:
                    continue
                inter = rec.get("interactions", {}).get(cid)
                if not inter or not inter.get("response"):
                    continue
                resp = inter["response"]
                req = inter["request"]
                op = f'{req["method"]} /{req["uri"].split("/", 3)[3]}'
                status = resp.get("status_code")
                try:
                    problem = json.loads(text(resp.get("content")))
                    errors = problem.get("errors") or [{"pointer": "", "message": problem.get("detail", "")}]
                except ValueError:
                    errors = [{"pointer": "", "message": text(resp.get("content"))[:100]}]
                for name in failed:
                    checks[name] += 1
                    for e in errors[:1]:
                        pointer = re.sub(r"/\d+", "/N", str(e.get("pointer", "")))
                        message = re.sub(r"-?\d[\d.e+-]*", "#", str(e.get("message", "")))
                        # "got quaternions, matrices" and the like: one cause, whichever keys.
                        message = re.sub(r"\bgot [a-z_, ]+$", "got <several>", message)
                        message = re.sub(r'unknown metric ".*?"', 'unknown metric "<x>"', message)[:120]
                        key = (name, op, status, pointer, message)
                        groups[key] += 1
                        first.setdefault(key, text(req.get("body")))
    if not groups:
        print("schemathesis summary: no failing answers in the report")
        return 0
    print("schemathesis summary: failing answers by check: "
          + ", ".join(f"{k} {v}" for k, v in checks.most_common()))
    for key, n in groups.most_common():
        name, op, status, pointer, message = key
        print(f"- [{name}] {op} -> {status} at {pointer or '(body)'}: {message}  (x{n})")
        print(f"    e.g. {first[key][:400]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
