#!/usr/bin/env python3
"""Plan through the reachplan API from a JSON scene file and write the joint table as CSV.

    python examples/plan_to_csv.py examples/table_pick.json --out table.csv
    python examples/plan_to_csv.py scene.json --url http://127.0.0.1:8000 --out -

The scene file is the body of ``POST /v1/plans`` (see ``openapi.json``): ``robot``, ``start``,
``goal: {position, tolerance_m}``, ``obstacles``, and any planning options. Only the Python
standard library is used. Exit status 0 with the table written, 1 when the service answers an
error (its code, field and message are printed), 2 when the service cannot be reached.
"""

from __future__ import annotations

import argparse
import json
import sys
import urllib.error
import urllib.request


def plan_csv(url: str, scene: dict, timeout_s: float) -> str:
    request = urllib.request.Request(
        url.rstrip("/") + "/v1/plans", data=json.dumps(scene).encode(), method="POST",
        headers={"Content-Type": "application/json", "Accept": "text/csv"})
    with urllib.request.urlopen(request, timeout=timeout_s) as response:
        return response.read().decode()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", help="JSON file: the body of POST /v1/plans")
    parser.add_argument("--url", default="http://127.0.0.1:8000")
    parser.add_argument("--out", default="table.csv", help="CSV file, or - for stdout")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds")
    args = parser.parse_args()
    with open(args.scene, encoding="utf-8") as f:
        scene = json.load(f)
    try:
        table = plan_csv(args.url, scene, args.timeout)
    except urllib.error.HTTPError as exc:
        try:
            error = json.loads(exc.read())["error"]
        except (ValueError, KeyError):
            error = {"code": str(exc.code), "message": exc.reason, "field": None}
        where = f" (field {error['field']})" if error.get("field") else ""
        print(f"error {exc.code} {error['code']}{where}: {error['message']}", file=sys.stderr)
        return 1
    except (urllib.error.URLError, OSError) as exc:
        print(f"cannot reach {args.url}: {exc}", file=sys.stderr)
        return 2
    if args.out == "-":
        sys.stdout.write(table)
    else:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(table)
    rows = table.count("\n") - 1
    duration = table.rstrip("\n").rsplit("\n", 1)[-1].split(",", 1)[0]
    print(f"{rows} rows, {float(duration):.3f} s of motion -> {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
