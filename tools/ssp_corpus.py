"""Run every SSP file under some folders with the engine and say what happened to each.

    python tools/ssp_corpus.py DIR [DIR ...] [--stop-time T] [--timeout S] [--json FILE]

Each ``.ssd`` and ``.ssp`` runs in its own process (an FMU may crash it), at its own
default experiment, its stop time capped at ``--stop-time``. A file is

- ``ran`` when the run reached its stop time, or ended where an FMU asked to terminate (a file
  without a stop time runs to ``--stop-time``: a user gives one);
- ``rejected`` when the engine refused it before the first step, with the one-line reason
  it gives a user (a model-exchange FMU, a missing binary, a feature not supported, an
  error in the file);
- ``failed`` when the run started and then failed, or when anything else than the
  engine's own error came out (a bug of ours), or the process died.

The table lists every file with its outcome and reason; the counts close it.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

_CHILD = r'''
import json, sys
from orchestrator import OrchestratorError
from orchestrator.execution import Execution, RunConfig
from orchestrator.ssp import read_system

path, cap = sys.argv[1], float(sys.argv[2])
try:
    system = read_system(path)
    probe = Execution(system, RunConfig(), times_required=False)
    stop = probe.experiment.stop
    probe.close()
    config = RunConfig(stop_time=min(stop, cap) if stop is not None else cap)  # a missing stop time is the user's
    execution = Execution(system, config)
except OrchestratorError as e:
    print(json.dumps({"outcome": "rejected", "reason": str(e)}))
    sys.exit(0)
except Exception as e:
    print(json.dumps({"outcome": "failed", "reason": f"internal error: {type(e).__name__}: {e}"}))
    sys.exit(0)
try:
    steps = execution.run([])
    note = f"terminated by {execution.terminated}" if execution.terminated else ""
    print(json.dumps({"outcome": "ran", "reason": note, "steps": steps, "stop": execution.stop_time}))
except OrchestratorError as e:
    print(json.dumps({"outcome": "failed", "reason": str(e)}))
except Exception as e:
    print(json.dumps({"outcome": "failed", "reason": f"internal error: {type(e).__name__}: {e}"}))
finally:
    execution.close()
    system.close()
'''


def classify(path: Path, cap: float, timeout: float) -> dict:
    try:
        child = subprocess.run([sys.executable, "-c", _CHILD, str(path), repr(cap)], capture_output=True, text=True,
                               timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"outcome": "failed", "reason": f"no result within {timeout:g} s"}
    lines = [line for line in child.stdout.splitlines() if line.startswith("{")]
    if not lines:
        return {"outcome": "failed", "reason": f"the process died (status {child.returncode}): "
                                               f"{(child.stderr.strip().splitlines() or [''])[-1]}"}
    return json.loads(lines[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--stop-time", type=float, default=10.0, help="cap on each run's stop time, s (default 10)")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds per file (default 300)")
    parser.add_argument("--json", type=Path, help="also write the results as JSON")
    args = parser.parse_args(argv)
    files = sorted({p for folder in args.folders for pattern in ("*.ssd", "*.ssp") for p in folder.rglob(pattern)})
    results = {}
    print("| file | outcome | reason |")
    print("|---|---|---|")
    for path in files:
        result = classify(path, args.stop_time, args.timeout)
        results[str(path)] = result
        reason = result.get("reason", "").replace("|", "/").replace(str(path.parent) + "/", "")
        print(f"| {path} | {result['outcome']} | {reason[:300]} |", flush=True)
    counts = {o: sum(1 for r in results.values() if r["outcome"] == o) for o in ("ran", "rejected", "failed")}
    print(f"\n{len(files)} files: {counts['ran']} ran, {counts['rejected']} rejected with a reason, "
          f"{counts['failed']} failed")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
