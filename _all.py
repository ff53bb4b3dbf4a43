import time, sys, numpy as np
from rtahs.config import RigConfig, ControllerConfig, CompensationConfig
from rtahs.rig.registry import build_rig
from rtahs.procedures.rths_benchmark import RthsBenchmark, RthsBenchmarkParams
from rtahs.execution import execute
from rtahs.recording import Recording
from rtahs import channels as ch
method=sys.argv[1]; extra=eval(sys.argv[2]) if len(sys.argv)>2 else {}
cases=eval(sys.argv[3]) if len(sys.argv)>3 else (1,2,3,4)
proc=RthsBenchmark()
for case in cases:
    rig_cfg=RigConfig(kind="vrths", vrths=eval(sys.argv[4]) if len(sys.argv)>4 else {})
    ctrl=ControllerConfig(dt_s=1/4096, compensation=CompensationConfig(method=method, **extra))
    p=RthsBenchmarkParams(building_case=case, compensation=method)
    plan=proc.prepare(p, rig_cfg, ctrl); rig=build_rig(rig_cfg, ctrl.dt_s)
    t=time.time(); out=execute(plan, rig, ctrl, seed=1); w=time.time()-t
    r=Recording(ctrl.dt_s, {c.name: out.record[:,i] for i,c in enumerate(ch.RECORD_CHANNELS)})
    m=proc.analyze(r,p).metrics
    print(case, out.status, out.reason[:90], f"{plan.duration_s/w:.0f} sim-s/s", " ".join(f"{k}={m[k]:.2f}" for k in ("J1","J2","J3","J4","J5","J6","J7","J8","J9")), flush=True)
