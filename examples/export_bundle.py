"""Export the shipped policy as a deployment bundle and run the bundle's own script.

The bundle is what a robot computer needs, with no hiercontrol installed: `policy.onnx` (with
the law, latency and joint order as metadata), `deploy.yaml`, the reference tables, the MuJoCo
model, `deploy_mujoco.py` (numpy, mujoco and onnxruntime only), which runs the 1 kHz loop, and
`hiercontrol_supervisor/`, the safety supervisor it runs on every tick (its config in
`deploy.yaml`).

    python examples/export_bundle.py [--out runs/example_bundle]
"""

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import hiercontrol as hc

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--out", default="runs/example_bundle")
args = p.parse_args()

out = Path(args.out)
if out.exists():
    shutil.rmtree(out)  # this example owns its folder
report = hc.export("default", out, bundle=True)
print("bundle:", ", ".join(sorted(f.name for f in out.iterdir())))
run = [sys.executable, str(out / "deploy_mujoco.py"), "--cmd-vel", "0.5", "--duration", "1"]
proc = subprocess.run(run, capture_output=True, text=True, check=True)
print(proc.stdout.strip().splitlines()[-1])
print("summary " + json.dumps({"files": len(list(out.iterdir())), "script_ok": True}))
