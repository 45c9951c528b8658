"""Issue 11's fault findings, replayed on whichever checkout is imported.

    .venv/bin/python experiments/repro_issue11.py                       # this checkout
    PYTHONPATH=/path/to/old/checkout .venv/bin/python experiments/repro_issue11.py   # e.g. the code before the fix

Uses only API that existed before the fix, so the two runs can be compared
line by line (docs/frames.md, "Faults", quotes both).
"""
import json, math, shutil, tempfile, threading, sys
from pathlib import Path
import numpy as np, cv2
import equitac_sdk
print("equitac_sdk from", equitac_sdk.__file__)
from equitac_sdk import TactileCorrector, TactileFrame, ActionChunk, CorrectorConfig
from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
from equitac_sdk.geometry import se3
from equitac_sdk.errors import EquitacError
frames = np.load(DEFAULT_BUNDLE/"demo_frames.npz")["frames"]; yaws = np.load(DEFAULT_BUNDLE/"demo_frames.npz")["yaws_rad"]
bg = cv2.resize(cv2.imread(str(DEFAULT_BUNDLE/"background.png"))[..., ::-1], (320, 240), interpolation=cv2.INTER_AREA)
f = frames[int(np.argmax(np.abs(yaws)))]
def chunk(m=4): return ActionChunk(se3.homogeneous(np.repeat(np.eye(3)[None], m, 0), np.zeros((m, 3))), np.zeros(m))
class Clock:
    t = 100.0
    def __call__(self): return self.t
def outcome(fn):
    try: return repr(fn())[:80]
    except EquitacError as e: return f"typed {type(e).__name__}"
    except Exception as e: return f"UNTYPED {type(e).__name__}: {str(e)[:60]}"
clk = Clock(); c = TactileCorrector.from_bundle(clock=clk)
for _ in range(10): clk.t += 1/30; c.correct(chunk(), TactileFrame(f, clk()))
a = c.alpha_rad; base = chunk(); clk.t += 1/30
r = c.correct(base, TactileFrame(bg, clk()))
R = base.T_world_tcp[0, :3, :3].T @ r.chunk.T_world_tcp[0, :3, :3]
print(f"1 snap back: alpha {math.degrees(a):+.1f} deg, refused frame ({r.status.value}) commands yaw {math.degrees(math.atan2(R[1,0], R[0,0])):+.1f} deg")
c = TactileCorrector.from_bundle(min_confidence=0.0)
exp = [c.estimator.estimate(c.reconstructor.reconstruct(x)).alpha_t_rad for x in frames[:8]]
c.reset(); out = []
def w(s):
    rng = np.random.default_rng(s)
    for _ in range(25):
        i = int(rng.integers(8)); out.append((i, c.correct(chunk(), frames[i])))
ts = [threading.Thread(target=w, args=(s,)) for s in range(4)]; [t.start() for t in ts]; [t.join() for t in ts]
bad = sum(1 for i, r in out if r.applied and abs(r.alpha_t_rad - exp[i]) > 1e-4)
print(f"2 concurrency: {bad} of {len(out)} applied estimates wrong with 4 threads")
tmp = Path(tempfile.mkdtemp())
def bundle_with(**ch):
    d = tmp / f"b{len(list(tmp.iterdir()))}"; shutil.copytree(DEFAULT_BUNDLE, d)
    raw = json.loads((d/"bundle.json").read_text()); raw.update(ch); (d/"bundle.json").write_text(json.dumps(raw)); return d
shutil.copyfile(DEFAULT_BUNDLE/"estimator.onnx", tmp/"x.onnx")
print("3 '../x.onnx':", outcome(lambda: load_bundle(bundle_with(estimator_file="../x.onnx")).estimator))
print("3 '../../../etc/passwd':", outcome(lambda: load_bundle(bundle_with(estimator_file="../../../etc/passwd"))))
d = bundle_with(); p = d/"estimator.onnx"; data = bytearray(p.read_bytes()); rng = np.random.default_rng(3)
for i in rng.integers(1000, len(data), 8): data[i] ^= 4
p.write_bytes(bytes(data)); print("3 bit flips:", outcome(lambda: load_bundle(d)))
for content in (b"[]", b"null", b"\xff\xfe"):
    d = bundle_with(); (d/"bundle.json").write_bytes(content); print("4 manifest", content, outcome(lambda: load_bundle(d)))
print("4 CorrectorConfig(k_p='x'):", outcome(lambda: CorrectorConfig(k_p="x")))
print("4 from_pos_axis_angle(strings):", outcome(lambda: ActionChunk.from_pos_axis_angle([["a"]*6])))
print("4 TactileFrame(img, 10**400):", outcome(lambda: TactileFrame(f, 10**400)))
c = TactileCorrector.from_bundle()
print("4 reset([0.1]):", outcome(lambda: c.reset([0.1])))
print("5 reset(10):", outcome(lambda: c.reset(10)), "reset(nan):", outcome(lambda: c.reset(float('nan'))))
print("5 max_frame_age_s=inf:", outcome(lambda: CorrectorConfig(max_frame_age_s=math.inf)))
print("5 enabled='no':", outcome(lambda: CorrectorConfig(enabled="no").enabled))
c = TactileCorrector.from_bundle()
print("5 BGR frame:", outcome(lambda: c.correct(chunk(), np.ascontiguousarray(f[..., ::-1])).status.value))
board = np.repeat(((np.indices((240, 320)).sum(0)//8)%2*255).astype(np.uint8)[..., None], 3, -1)
print("5 checkerboard:", outcome(lambda: TactileCorrector.from_bundle().correct(chunk(), board).status.value))
print("5 3x4 noise:", outcome(lambda: TactileCorrector.from_bundle().correct(chunk(), np.random.default_rng(0).integers(0,255,(3,4,3),dtype=np.uint8)).status.value))
